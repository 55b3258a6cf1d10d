"""Fixtures for the solver tests: run the real binary under mpirun and read its result file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
SOLVER = REPO / "solver" / "build" / "lbdem"
MPI_ENV = {
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
}


@dataclass
class Run:
    returncode: int
    stdout: str
    stderr: str
    result: Path

    def events(self) -> list[dict[str, Any]]:
        import json

        return [json.loads(line) for line in self.stdout.splitlines() if line.startswith("{")]


@dataclass
class Result:
    attrs: dict[str, Any]
    series: dict[str, np.ndarray]
    units: dict[str, str]
    profiles: dict[str, np.ndarray]
    lattice: dict[str, Any]
    timing: dict[str, Any]


def write_case(case: dict[str, Any], path: Path) -> Path:
    path.write_text(yaml.safe_dump(case, sort_keys=False))
    return path


def run_case(
    case: dict[str, Any] | Path,
    workdir: Path,
    ranks: int = 1,
    args: tuple[str, ...] = (),
    timeout: float = 600,
    name: str = "case.yaml",
    mpirun: bool = False,
) -> Run:
    """Run lbdem on a case (a mapping, written to YAML, or a file) in workdir."""
    workdir.mkdir(parents=True, exist_ok=True)
    path = case if isinstance(case, Path) else write_case(case, workdir / name)
    output = workdir / (Path(name).stem + ".h5")
    launcher = (
        ["mpirun", "-n", str(ranks)] if ranks > 1 or mpirun else []
    )  # one rank: run it directly
    cmd = [*launcher, str(SOLVER), str(path), "-output", str(output), *args]
    env = {**os.environ, **MPI_ENV}
    proc = subprocess.run(
        cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    return Run(proc.returncode, proc.stdout, proc.stderr, output)


def start_run(workdir: Path, case: dict[str, Any], *args: str, progress: bool = True) -> Any:
    """lbdem on one rank in the background, in workdir, its result workdir/case.h5: with
    progress, its JSON lines (a progress line every 0.02 s) on a text stdout pipe, else no
    stdout at all. The kill tests below end it."""
    path = write_case(case, workdir / "case.yaml")
    cmd = [str(SOLVER), str(path), "-output", str(workdir / "case.h5")]
    if progress:
        cmd += ["-progress_interval", "0.02"]
    return subprocess.Popen(
        [*cmd, *args],
        cwd=workdir,
        env={**os.environ, **MPI_ENV},
        stdout=subprocess.PIPE if progress else subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=progress,
    )


def stop_after_first_progress(proc: Any) -> dict[str, Any]:
    """SIGTERM a start_run once it has printed its first progress line; it must stop with a
    checkpoint (exit 4, DESIGN.md 6); its end line."""
    assert proc.stdout is not None
    while json.loads(proc.stdout.readline())["event"] != "progress":
        pass
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 4
    return dict(json.loads(out.splitlines()[-1]))


def sigkill(proc: Any) -> tuple[str, bool]:
    """Kill -9 a start_run: what it printed still unread, and whether the kill ended it (not
    its own end first)."""
    proc.send_signal(signal.SIGKILL)
    out, _ = proc.communicate(timeout=60)
    return out or "", proc.returncode == -signal.SIGKILL


def sigkill_past_step(proc: Any, target: int) -> tuple[list[str], bool]:
    """Kill -9 a start_run after its first progress line at or past step target, so that the
    kill lands while the run goes on however fast the machine: every line it printed, and
    whether the kill ended it."""
    assert proc.stdout is not None
    seen = []
    for line in proc.stdout:  # a progress line every 0.02 s
        seen.append(line)
        if '"progress"' in line and json.loads(line)["step"] >= target:
            break
    out, hit = sigkill(proc)
    return "".join(seen).splitlines() + out.splitlines(), hit


def last_progress_step(lines: list[str]) -> int:
    """The step of the last progress line (each printed after its row was flushed); 0 if none."""
    progress = [json.loads(line) for line in lines if '"progress"' in line]
    return int(progress[-1]["step"]) if progress else 0


def datasets(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of a result file by its path, but the wall-clock column (the one that differs
    between runs): what bitwise comparisons compare."""
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda name, obj: (
                out.__setitem__(name, obj[...]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return {k: v for k, v in out.items() if k != "series/wall_time"}


def read_result(path: Path) -> Result:
    def text(v: Any) -> Any:
        return v.decode() if isinstance(v, bytes) else v

    with h5py.File(path, "r") as f:
        series = {k: f["series"][k][...] for k in f["series"]}
        units = {k: text(f["series"][k].attrs["units"]) for k in f["series"]}
        profiles = {k: f["profiles"][k][...] for k in f["profiles"]} if "profiles" in f else {}
        timing = {k: text(v) for k, v in f["timing"].attrs.items()} if "timing" in f else {}
        return Result(
            attrs={k: text(v) for k, v in f.attrs.items()},
            series=series,
            units=units,
            profiles=profiles,
            lattice=dict(f["lattice"].attrs.items()),
            timing=timing,
        )


def channel_case(
    ny: int = 16,
    nx: int = 4,
    nz: int = 4,
    dx: float = 0.4e-6,
    walls: str = "smooth",
    gradient: float = 1.0e5,
    tau: float = 1.0,
    **run: Any,
) -> dict[str, Any]:
    """A clear-fluid channel of nx x ny x nz nodes (SI, water-like)."""
    case: dict[str, Any] = {
        "name": f"channel-{ny}",
        "domain": {"length": nx * dx, "width": ny * dx, "depth": nz * dx},
        "lattice": {"dx": dx, "tau": tau},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": gradient},
        "walls": {"type": walls},
        "run": run or {"steps": 100},
        "output": {"series_interval": 50, "profile_interval": 100, "profile_bins": ny},
    }
    return case


@pytest.fixture(scope="session")
def solver() -> Path:
    if not SOLVER.exists():
        pytest.fail(f"{SOLVER} is missing: run `make build` first")
    return SOLVER
