"""Snapshot benchmark (`make bench`): what a snapshot costs when a run takes 10,000 of them, in
time and in bytes written, against the same run with its series rows alone, and the size of
the XDMF file; for two small scenes (two particles without fluid, the scene of the issue that
made the XDMF append in place, and a 4 x 16 x 4 fluid channel), plus the issue's own figure
(20,000 steps, a snapshot every 10). One rank. Times are the result's /timing total (the
stepping stage), the median of --repeat runs; bytes written are wchar of /proc/PID/io.
Prints one JSON object and writes bench/results/snapshots.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
ENV = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
DX = 0.4e-6
CONTACT = {"young_modulus": 1.0e7, "poisson_ratio": 0.3, "restitution": 0.8, "friction": 0.5}


def particles(steps: int, snapshot_interval: int) -> dict[str, Any]:
    """Two particles between smooth walls, no fluid (tests/solver/test_snapshots.py)."""
    return {
        "name": "bench-snapshots-particles",
        "domain": {"length": 16 * DX, "width": 50 * DX, "depth": 16 * DX},
        "lattice": {"dx": DX},
        "walls": {"type": "smooth"},
        "particles": {
            "density": 1000.0,
            "positions": [4e-6, 5e-6, 4e-6, 1.0e-6, 4e-6, 12e-6, 4e-6, 1.2e-6],
            "velocities": [0.01, 0, 0, 0, 0.01, 0],
            "contact": CONTACT,
        },
        "dem": {"dt": 1.0e-10},
        "run": {"steps": steps},
        "output": {"series_interval": 10, "snapshot_interval": snapshot_interval},
    }


def fluid(steps: int, snapshot_interval: int) -> dict[str, Any]:
    """A 4 x 16 x 4 channel between smooth walls under a pressure gradient."""
    return {
        "name": "bench-snapshots-fluid",
        "domain": {"length": 4 * DX, "width": 16 * DX, "depth": 4 * DX},
        "lattice": {"dx": DX, "tau": 1.0},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 1.0e5},
        "walls": {"type": "smooth"},
        "run": {"steps": steps},
        "output": {
            "series_interval": 10,
            "profile_interval": steps,
            "profile_bins": 16,
            "snapshot_interval": snapshot_interval,
        },
    }


def run(solver: Path, case: dict[str, Any], workdir: Path) -> dict[str, Any]:
    """One run: stepping seconds, process seconds, bytes written, XDMF size, rows' wall times."""
    workdir.mkdir(parents=True, exist_ok=True)
    path = workdir / "case.yaml"
    path.write_text(yaml.safe_dump(case))
    (workdir / "case.xdmf").unlink(missing_ok=True)
    start = time.perf_counter()
    proc = subprocess.Popen(
        [str(solver), str(path), "-output", str(workdir / "case.h5")],
        cwd=workdir,
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.waitid(
        os.P_PID, proc.pid, os.WEXITED | os.WNOWAIT
    )  # exited, not reaped: its counters are still there
    wall = time.perf_counter() - start
    io = dict(line.split(": ") for line in Path(f"/proc/{proc.pid}/io").read_text().splitlines())
    if proc.wait():
        raise RuntimeError(f"lbdem failed on {path}")
    with h5py.File(workdir / "case.h5", "r") as f:
        total = float(f["timing"].attrs["total"])
        rows = np.diff(f["series/wall_time"][...])
        snapshots = int(f["snapshots/step"].shape[0]) if "snapshots" in f else 0
    xdmf = workdir / "case.xdmf"
    quarter = rows.size // 4
    return {
        "seconds": total,
        "process_seconds": wall,
        "bytes_written": int(io["wchar"]),
        "snapshots": snapshots,
        "xdmf_bytes": xdmf.stat().st_size if xdmf.exists() else 0,
        "row_seconds_last_over_first_quarter": float(
            np.median(rows[-quarter:]) / np.median(rows[:quarter])
        ),
    }


def compare(
    solver: Path, scene: str, steps: int, interval: int, repeat: int, tmp: Path
) -> dict[str, Any]:
    """The scene with snapshots against its series rows alone, the median of `repeat` runs each."""
    make = particles if scene == "particles" else fluid
    runs: dict[str, list[dict[str, Any]]] = {"series": [], "snapshots": []}
    for k in range(repeat):  # interleaved, so that a change of load touches both alike
        runs["series"].append(run(solver, make(steps, 0), tmp / f"{scene}-{steps}-series-{k}"))
        runs["snapshots"].append(
            run(solver, make(steps, interval), tmp / f"{scene}-{steps}-snap-{k}")
        )
    series = statistics.median(r["seconds"] for r in runs["series"])
    snap = statistics.median(r["seconds"] for r in runs["snapshots"])
    last = runs["snapshots"][-1]
    n = last["snapshots"]
    written = statistics.median(s["bytes_written"] for s in runs["snapshots"]) - statistics.median(
        s["bytes_written"] for s in runs["series"]
    )
    return {
        "scene": scene,
        "steps": steps,
        "snapshot_interval": interval,
        "snapshots": n,
        "series_only_seconds": series,
        "with_snapshots_seconds": snap,
        "seconds_range": [
            min(r["seconds"] for r in runs["snapshots"]),
            max(r["seconds"] for r in runs["snapshots"]),
        ],
        "seconds_per_snapshot": (snap - series) / n,
        "bytes_written_per_snapshot": written / n,
        "xdmf_bytes": last["xdmf_bytes"],
        "xdmf_bytes_per_snapshot": last["xdmf_bytes"] / n,
        "row_seconds_last_over_first_quarter": statistics.median(
            r["row_seconds_last_over_first_quarter"] for r in runs["snapshots"]
        ),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--solver", type=Path, default=SOLVER, help="the lbdem binary (default: this checkout's)"
    )
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--scenes", nargs="+", default=["issue", "particles", "fluid"])
    parser.add_argument("--json", type=Path, default=REPO / "bench" / "results" / "snapshots.json")
    args = parser.parse_args()
    report: dict[str, Any] = {"solver": str(args.solver)}
    with tempfile.TemporaryDirectory() as tmp:
        if "issue" in args.scenes:  # the figure: 20,000 steps, 2,001 snapshots
            report["issue"] = compare(args.solver, "particles", 20000, 10, args.repeat, Path(tmp))
        for scene in ("particles", "fluid"):
            if scene in args.scenes:  # 10,001 snapshots
                report[scene] = compare(args.solver, scene, 100000, 10, args.repeat, Path(tmp))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
