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
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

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


def suspension_channel(
    name: str, particles: dict[str, Any], steps: int, profile_interval: int
) -> dict[str, Any]:
    """Particles in a 20 x 24 x 20 node channel of water between smooth walls (dx = 0.4 um,
    tau = 1, G = 2 MPa/m), a series row every 10 steps, profiles in 6 bins."""
    dx = 0.4e-6
    return {
        "name": name,
        "domain": {"length": 20 * dx, "width": 24 * dx, "depth": 20 * dx},
        "lattice": {"dx": dx, "tau": 1.0},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e6},
        "walls": {"type": "smooth"},
        "particles": particles,
        "run": {"steps": steps},
        "output": {
            "series_interval": 10,
            "profile_interval": profile_interval,
            "profile_bins": 6,
        },
    }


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


def reference_run(case: dict[str, Any], name: str) -> Path:
    """The case run once directly with mpirun in BASE/name, as the service runs it: with the
    service's wall-time limit (120 s) added, which the physics does not depend on."""
    folder = BASE / name
    folder.mkdir()
    served = {**case, "run": {**case["run"], "max_wall_time": 120.0}}
    (folder / "in.yaml").write_text(yaml.safe_dump(served))
    return direct_run(folder / "in.yaml", folder / "run")


def session_of(pid: int) -> set[str]:
    """The session id of a process (one mpirun tree, one session); empty once it is gone."""
    try:
        return {Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[3]}
    except OSError:
        return set()


def slurm_job_of(pid: int) -> set[bytes]:
    """The SLURM_JOB_ID of a process's environment (none outside Slurm, or once it is gone)."""
    try:
        environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    except OSError:
        return set()
    return {e for e in environ if e.startswith(b"SLURM_JOB_ID=")}


class FolderSampler:
    """Counts, every 20 ms, how many distinct marks (``mark(pid)``: a session, a Slurm job)
    the processes running in a job's folder carry: ``most`` is the largest count seen (at most
    one attempt may be alive at any time), ``samples`` how many samples it took."""

    def __init__(self, folder: Path, mark: Callable[[int], set[Any]]) -> None:
        self.folder, self.mark, self.most, self.samples = folder, mark, 0, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            marks: set[Any] = set()
            for pid in processes_in(self.folder):
                marks |= self.mark(pid)
            self.most = max(self.most, len(marks))
            self.samples += 1
            self._stop.wait(0.02)

    def __enter__(self) -> FolderSampler:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()
