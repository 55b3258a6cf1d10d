"""The FastAPI app: ``uvicorn lbdem.api.main:app``."""

from __future__ import annotations

import json
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .. import __version__
from ..config import Settings, settings
from ..jobs import IllegalTransition, QueueUnavailable
from .deps import get_settings
from .routes import cases, health, jobs, studies, ui


class _TooLarge(Exception):
    pass


class BodyLimit:
    """Refuse request bodies above a size (413), by Content-Length and while reading."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for key, value in scope.get("headers", []):
            if key == b"content-length" and value.isdigit() and int(value) > self.max_bytes:
                await self._refuse(send)
                return
        received, started = 0, False

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    raise _TooLarge
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if not started:
                await self._refuse(send)

    async def _refuse(self, send: Send) -> None:
        body = json.dumps(
            {"detail": f"request body larger than the limit of {self.max_bytes} bytes"}
        ).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


def create_app(app_settings: Settings | None = None) -> FastAPI:
    """The app; with ``app_settings``, those replace the environment's settings."""
    s = app_settings or settings
    app = FastAPI(
        title="lbdem job service",
        version=__version__,
        description="Submit lbdem cases, follow their progress, fetch their results.",
    )
    if app_settings is not None:
        app.dependency_overrides[get_settings] = lambda: app_settings
    app.include_router(jobs.router)
    app.include_router(cases.router)
    app.include_router(studies.router)
    app.include_router(health.router)
    app.include_router(ui.router)
    app.include_router(ui.root_router)
    app.mount("/ui/static", ui.static, name="ui-static")
    app.add_middleware(BodyLimit, max_bytes=s.max_request_bytes)

    @app.exception_handler(IllegalTransition)
    async def illegal(_: Request, exc: IllegalTransition) -> JSONResponse:
        """A transition the job's state does not allow (lbdem.jobs): 409 with the reason."""
        return JSONResponse(status_code=409, content={"detail": str(exc)})

    @app.exception_handler(QueueUnavailable)
    async def unqueued(_: Request, exc: QueueUnavailable) -> JSONResponse:
        """The broker did not take a job's message: 503 (the job was failed with it)."""
        return JSONResponse(
            status_code=503, content={"detail": f"the job queue is unavailable: {exc}"}
        )

    def openapi() -> dict[str, Any]:
        """FastAPI's document, with the submission body's schemas (the case, typed)."""
        fresh = app.openapi_schema is None
        document = FastAPI.openapi(app)
        if fresh:
            document.setdefault("components", {}).setdefault("schemas", {})
            document["components"]["schemas"].update(jobs.BODY_SCHEMAS)
            document["components"]["schemas"].update(studies.BODY_SCHEMAS)
        return document

    app.openapi = openapi  # type: ignore[method-assign]
    return app


app = create_app()
