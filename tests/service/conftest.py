"""Fixtures for the service tests: a real Redis server, a real Celery worker, the API.

Everything listens on loopback ports chosen free at start, lives in one temporary folder,
and is torn down at the end; the last teardown checks that no solver process is left.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from lbdem import config

from service_helpers import (
    API_KEYS,
    BASE,
    ENV,
    REDIS_PORT,
    REPO,
    VENV_BIN,
    free_port,
    processes_in,
    solver_processes,
    tiny_case,
    wait_until,
)

config.reload_settings()
if "lbdem.worker.celery" in sys.modules:
    sys.modules["lbdem.worker.celery"].app.conf.broker_url = ENV["LBDEM_REDIS_URL"]


def _kill_group(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM, wait: float = 15) -> None:
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)
    try:
        proc.wait(timeout=wait)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)


class Worker:
    """One Celery worker subprocess (its own process group), restartable."""

    def __init__(self, redis: Any, env: dict[str, str] | None = None, tag: str = "test") -> None:
        self.redis = redis
        self.env = {**ENV, **(env or {})}
        self.tag = tag
        self.proc: subprocess.Popen[bytes] | None = None
        self.count = 0

    def start(self) -> None:
        self.count += 1
        name = f"{self.tag}{self.count}@lbdem"
        prefix = "worker" if self.tag == "test" else f"worker-{self.tag}"
        self.log = open(BASE / f"{prefix}{self.count}.log", "wb")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [
                str(VENV_BIN / "celery"),
                "-A",
                "lbdem.worker",
                "worker",
                "--loglevel",
                "INFO",
                "--concurrency",
                "1",
                "--queues",
                self.env.get("LBDEM_QUEUE", "lbdem"),
                "--hostname",
                name,
                "--without-gossip",
                "--without-mingle",
            ],
            cwd=BASE,
            env={**os.environ, **self.env},
            stdout=self.log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        wait_until(
            lambda: self.redis.exists(f"lbdem:worker:{name}"),
            60,
            what=f"worker {name} ready",
        )

    def stop(self) -> None:
        if self.proc is not None:
            _kill_group(self.proc, signal.SIGTERM)
            self.log.close()

    def kill(self) -> None:
        """SIGKILL the worker's whole process group (main process and pool)."""
        assert self.proc is not None
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=10)
        self.log.close()


@pytest.fixture(scope="session")
def redis_server() -> Iterator[Any]:
    import redis

    folder = BASE / "redis"
    folder.mkdir()
    proc = subprocess.Popen(
        [
            shutil.which("redis-server") or "/usr/bin/redis-server",
            "--port",
            str(REDIS_PORT),
            "--bind",
            "127.0.0.1",
            "--dir",
            str(folder),
            "--save",
            "",
            "--appendonly",
            "no",
        ],
        stdout=open(folder / "redis.log", "wb"),  # noqa: SIM115
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    client = redis.Redis.from_url(ENV["LBDEM_REDIS_URL"])

    def up() -> bool:
        try:
            return bool(client.ping())
        except redis.ConnectionError:
            return False

    wait_until(up, 20, what="redis-server")
    yield client
    _kill_group(proc)


@pytest.fixture(scope="session")
def worker(redis_server: Any) -> Iterator[Worker]:
    w = Worker(redis_server)
    w.start()
    yield w
    w.stop()
    leftover = solver_processes()
    for pid in leftover:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    assert not leftover, f"solver processes left after the tests: {leftover}"


@pytest.fixture(scope="session")
def client(worker: Worker) -> Iterator[Any]:
    """The API in-process (TestClient), without API keys."""
    from fastapi.testclient import TestClient

    from lbdem.api.main import create_app

    with TestClient(create_app(config.Settings())) as c:
        yield c


@pytest.fixture(scope="session")
def api_url(worker: Worker) -> Iterator[str]:
    """The API under uvicorn on a loopback port, with two API keys configured."""
    import httpx

    port = free_port()
    log = open(BASE / "uvicorn.log", "wb")  # noqa: SIM115
    proc = subprocess.Popen(
        [
            str(VENV_BIN / "uvicorn"),
            "lbdem.api.main:app",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
        ],
        cwd=BASE,
        env={**os.environ, **ENV, "LBDEM_API_KEYS": ",".join(API_KEYS)},
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"

    def up() -> bool:
        try:
            return httpx.get(f"{url}/health", timeout=2).status_code in (200, 503)
        except httpx.HTTPError:
            return False

    wait_until(up, 30, what="uvicorn")
    yield url
    _kill_group(proc)
    log.close()


@pytest.fixture(scope="session")
def cases_dir() -> Path:
    """Bundled cases for the /cases routes (a folder of our own, not the repository's)."""
    folder = Path(ENV["LBDEM_CASES_DIR"])
    (folder / "regression").mkdir(parents=True, exist_ok=True)
    (folder / "demo.yaml").write_text(yaml.safe_dump(tiny_case(name="demo")))
    (folder / "regression" / "channel.yaml").write_text(
        yaml.safe_dump(tiny_case(name="channel-regression"))
    )
    return folder


@pytest.fixture(scope="session")
def worker_class() -> type[Worker]:
    """The Worker class, for tests that start workers of their own."""
    return Worker


@pytest.fixture(scope="session")
def slurm_cluster() -> Iterator[dict[str, str]]:
    """A one-host Slurm (munged, slurmctld, slurmd) from service/scripts/slurm-local.sh, all of
    it under the tests' folder; yields the environment its clients need (SLURM_CONF)."""
    missing = [b for b in ("munged", "slurmctld", "slurmd", "sbatch") if not _which_sbin(b)]
    if missing:
        pytest.skip(
            f"Slurm is not installed ({', '.join(missing)} missing): "
            "`make deps` installs Debian's slurm-wlm and munge"
        )
    folder = BASE / "slurm"
    script = REPO / "service" / "scripts" / "slurm-local.sh"
    up = subprocess.run(
        ["bash", str(script), "up", str(folder)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert up.returncode == 0, f"slurm-local.sh up failed:\n{up.stdout}\n{up.stderr}"
    env = {"SLURM_CONF": str(folder / "slurm.conf")}
    yield env
    subprocess.run(["bash", str(script), "down", str(folder)], timeout=60, check=False)
    # slurmstepd outlives slurmd: end what a failed test may have left, by session.
    for pid in processes_in(folder):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def _which_sbin(name: str) -> str | None:
    return shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin")


def pytest_sessionfinish() -> None:
    if not os.environ.get("LBDEM_KEEP_TEST_DIR"):
        shutil.rmtree(BASE, ignore_errors=True)
