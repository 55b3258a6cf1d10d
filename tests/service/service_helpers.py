"""Helpers of the service tests: the environment, tiny cases, polling, process checks.

Imported by conftest.py before the lbdem package, so the package reads this environment.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
VENV_BIN = Path(sys.executable).parent
BASE = Path(tempfile.mkdtemp(prefix="lbdem-service-tests-"))
API_KEYS = ("key-alice-0123456789", "key-bob-9876543210")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


REDIS_PORT = free_port()
ENV = {
    "LBDEM_REDIS_URL": f"redis://127.0.0.1:{REDIS_PORT}/0",
    "LBDEM_DATA_DIR": str(BASE / "data"),
    "LBDEM_CASES_DIR": str(BASE / "cases"),
    "LBDEM_SOLVER": os.environ.get("LBDEM_SOLVER", str(REPO / "solver" / "build" / "lbdem")),
    "LBDEM_LEASE_TTL": "3",
    "LBDEM_POLL_INTERVAL": "0.2",
    "LBDEM_CANCEL_GRACE": "3",
    "LBDEM_MAX_WALL_TIME": "120",
    "LBDEM_WALL_TIME_SLACK": "10",
    "LBDEM_VISIBILITY_TIMEOUT": "600",
    "LBDEM_PROGRESS_WRITE_INTERVAL": "0.2",
    "LBDEM_MAX_RANKS": "4",
    "LBDEM_MAX_STEPS": "5000000",
    "LBDEM_MAX_NODES": "100000",
    "LBDEM_MAX_REQUEST_BYTES": "200000",
    "LBDEM_API_KEYS": "",
}
os.environ.update(ENV)

SOLVER = Path(ENV["LBDEM_SOLVER"])
needs_solver = pytest.mark.skipif(
    not os.access(SOLVER, os.X_OK),
    reason=f"solver not built: {SOLVER} (run make build)",
)


def tiny_case(steps: int = 200, name: str = "tiny", **sections: Any) -> dict[str, Any]:
    """An 8 x 16 x 4 pure-fluid channel (smooth walls, forced) that runs in well under 1 s."""
    case: dict[str, Any] = {
        "name": name,
        "domain": {"length": 3.2e-6, "width": 6.4e-6, "depth": 1.6e-6},
        "lattice": {"dx": 0.4e-6, "tau": 1.0},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 1.0e5},
        "walls": {"type": "smooth"},
        "run": {"steps": steps},
        "output": {"series_interval": 10, "profile_interval": 50, "profile_bins": 8},
    }
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(case.get(key), dict):
            case[key].update(value)
        else:
            case[key] = value
    return case


#: Steps of a job that runs for a few seconds (a small grid at about 10 MLUPS).
LONG_STEPS = 2_000_000
MEDIUM_STEPS = 60_000


def wait_until(
    predicate: Callable[[], Any], timeout: float, interval: float = 0.1, what: str = ""
) -> Any:
    """Poll until predicate() is truthy (returns it); fail after timeout seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what or predicate}")
        time.sleep(interval)


def processes_in(folder: Path) -> list[int]:
    """Live processes whose working directory is folder (mpirun and the ranks of a job)."""
    found = []
    target = str(folder.resolve())
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            if os.readlink(f"/proc/{entry}/cwd") != target:
                continue
            state = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            found.append(int(entry))
    return found


def solver_processes() -> list[int]:
    """Live solver processes started from the tests' data folder."""
    jobs = BASE / "data" / "jobs"
    return [
        pid for entry in (jobs.iterdir() if jobs.is_dir() else []) for pid in processes_in(entry)
    ]


def wait_job(
    c: Any, job_id: str, timeout: float = 60, headers: dict[str, str] | None = None
) -> Any:
    """Poll GET /jobs/{id} until the job has ended; returns the record."""
    ended = {"completed", "stopped", "failed", "unstable", "cancelled"}

    def done() -> Any:
        r = c.get(f"/jobs/{job_id}", headers=headers or {})
        assert r.status_code == 200, r.text
        return r.json() if r.json()["status"] in ended else None

    return wait_until(done, timeout, interval=0.1, what=f"job {job_id} to end")


def wait_running(c: Any, job_id: str, timeout: float = 60) -> Any:
    """Poll until the job runs and has reported progress; returns the record."""

    def ready() -> Any:
        job = c.get(f"/jobs/{job_id}").json()
        return job if job["status"] == "running" and job["progress"]["step"] > 0 else None

    return wait_until(ready, timeout, what=f"job {job_id} running with progress")


def direct_run(case_yaml: Path, folder: Path, ranks: int = 1) -> Path:
    """The same case run with mpirun directly (not through the service)."""
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(case_yaml, folder / "case.yaml")
    cmd = ["mpirun", "-n", str(ranks)]
    if os.geteuid() == 0:
        cmd += ["--allow-run-as-root", "--oversubscribe"]
    cmd += [str(SOLVER), "case.yaml", "-output", "direct.h5"]
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return folder / "direct.h5"


def job_folder(job_id: str) -> Path:
    return BASE / "data" / "jobs" / job_id
