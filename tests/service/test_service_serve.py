"""service/scripts/serve.sh (make serve): Redis, the API on $PORT and a worker; Ctrl-C ends all."""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path
from typing import Any

import httpx

from service_helpers import (
    BASE,
    ENV,
    REPO,
    VENV_BIN,
    free_port,
    needs_solver,
    tiny_case,
    wait_until,
)

SERVE = REPO / "service" / "scripts" / "serve.sh"


def group_members(pgid: int) -> list[tuple[int, str]]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if fields[0] != "Z" and int(fields[2]) == pgid:
                out.append((int(entry), cmd))
    return out


def start(env: dict[str, str], name: str) -> tuple[subprocess.Popen[bytes], str]:
    port = free_port()
    folder = BASE / name
    folder.mkdir()
    full = {k: v for k, v in os.environ.items() if not k.startswith("LBDEM_")}
    full.update({"PORT": str(port), "LBDEM_DATA_DIR": str(folder), "VENV": str(VENV_BIN.parent)})
    full.update({"LBDEM_SOLVER": ENV["LBDEM_SOLVER"], **env})
    proc = subprocess.Popen(
        ["bash", str(SERVE)],
        env=full,
        stdout=open(folder / "serve.log", "wb"),  # noqa: SIM115
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    return proc, f"http://127.0.0.1:{port}"


def healthy(url: str) -> Any:
    try:
        r = httpx.get(f"{url}/health", timeout=2)
    except httpx.HTTPError:
        return None
    return r.json() if r.status_code == 200 else None


def ctrl_c(proc: subprocess.Popen[bytes]) -> None:
    """What a terminal does on Ctrl-C: SIGINT to the whole foreground process group."""
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=30)
    wait_until(lambda: not group_members(proc.pid), 20, what="every serve.sh child to exit")


@needs_solver
def test_serve_starts_redis_api_worker_and_stops_them(redis_server: Any) -> None:
    redis_port = free_port()
    proc, url = start({"REDIS_PORT": str(redis_port)}, "serve-own-redis")
    try:
        body = wait_until(lambda: healthy(url), 60, interval=0.3, what="serve.sh healthy")
        commands = " ".join(cmd for _, cmd in group_members(proc.pid))
        assert f"redis-server 127.0.0.1:{redis_port}" in commands
        assert "uvicorn" in commands and "celery" in commands
        assert body["workers"]["names"]
        r = httpx.post(f"{url}/cases/check", json={"case": tiny_case()}, timeout=30)
        assert r.status_code == 200 and r.json()["ok"] is True
    finally:
        ctrl_c(proc)
    assert group_members(proc.pid) == []


@needs_solver
def test_serve_uses_given_redis(redis_server: Any) -> None:
    proc, url = start({"LBDEM_REDIS_URL": ENV["LBDEM_REDIS_URL"].replace("/0", "/3")}, "serve-ext")
    try:
        wait_until(lambda: healthy(url), 60, interval=0.3, what="serve.sh healthy")
        commands = [cmd for _, cmd in group_members(proc.pid)]
        assert not any("redis-server" in cmd for cmd in commands), commands
    finally:
        ctrl_c(proc)
