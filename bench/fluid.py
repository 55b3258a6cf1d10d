"""Fluid benchmark (`make bench`): MLUPS of the D3Q27 kernel against the memory-bandwidth
roofline measured in the same run, and one rank against two on the same lattice.

Roofline: each lattice update reads and writes 27 doubles, 432 bytes, so the bandwidth-bound
rate is bandwidth / 432 B. The bandwidth is the best of STREAM copy and triad on one core,
counted as STREAM counts it (bench/stream.c). Writes bench/results/fluid.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import yaml

REPO = Path(__file__).resolve().parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
STREAM = REPO / "solver" / "build" / "stream"
BYTES_PER_UPDATE = 27 * 2 * 8
ENV = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}

# 128 x 128 x 64 nodes: 0.9 GB of populations, far beyond the caches
CASE = {
    "name": "bench-fluid",
    "domain": {"length": 128 * 0.4e-6, "width": 128 * 0.4e-6, "depth": 64 * 0.4e-6},
    "lattice": {"dx": 0.4e-6, "tau": 1.0},
    "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e6},
    "walls": {"type": "smooth"},
    "run": {"steps": 60},
    "output": {"series_interval": 1000, "profile_interval": 100000},
}


def bandwidth() -> dict[str, float]:
    runs = [json.loads(subprocess.run([str(STREAM)], capture_output=True, text=True, check=True).stdout) for _ in range(3)]
    return {
        "copy_GBps": max(r["copy_GBps"] for r in runs),
        "triad_GBps": max(r["triad_GBps"] for r in runs),
    }


def bandwidth_two_cores() -> float:
    """Two STREAM processes at once: the bandwidth two ranks share (best of three, triad or copy)."""
    best = 0.0
    for _ in range(3):
        procs = [subprocess.Popen([str(STREAM)], stdout=subprocess.PIPE, text=True) for _ in range(2)]
        runs = [json.loads(p.communicate()[0]) for p in procs]
        best = max(best, sum(max(r["copy_GBps"], r["triad_GBps"]) for r in runs))
    return best


def fluid(ranks: int, workdir: Path) -> dict[str, float]:
    case = workdir / "bench.yaml"
    case.write_text(yaml.safe_dump(CASE))
    output = workdir / f"bench{ranks}.h5"
    cmd = ["mpirun", "--bind-to", "core", "-n", str(ranks), str(SOLVER), str(case), "-output", str(output)]
    subprocess.run(cmd, cwd=workdir, env=ENV, capture_output=True, check=True)
    with h5py.File(output, "r") as f:
        t = {k: float(v) for k, v in f["timing"].attrs.items() if k != "unit"}
        nodes = int(f["lattice"].attrs["nx"] * f["lattice"].attrs["ny"] * f["lattice"].attrs["nz"])
    steps = CASE["run"]["steps"]
    return {
        "ranks": ranks,
        "mlups": t["mlups"],
        "kernel_mlups": nodes * steps / t["collide_stream"] / 1e6,
        "seconds": t["total"],
        "halo_fraction": t["halo"] / t["total"],
    }


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        bw = bandwidth()
        bw2 = bandwidth_two_cores()
        one = max((fluid(1, Path(tmp)) for _ in range(2)), key=lambda r: r["mlups"])
        two = max((fluid(2, Path(tmp)) for _ in range(2)), key=lambda r: r["mlups"])
    best = max(bw.values())
    roofline = best * 1e9 / BYTES_PER_UPDATE / 1e6
    roofline2 = bw2 * 1e9 / BYTES_PER_UPDATE / 1e6
    report = {
        "lattice": [128, 128, 64],
        "tau": 1.0,
        "forcing": True,
        "bandwidth": bw,
        "roofline_mlups": roofline,
        "one_rank": one,
        "two_ranks": two,
        "fraction_of_roofline_one_rank": one["mlups"] / roofline,
        "kernel_fraction_of_roofline_one_rank": one["kernel_mlups"] / roofline,
        "two_over_one_ranks": two["mlups"] / one["mlups"],
        "bandwidth_two_cores_GBps": bw2,
        "roofline_mlups_two_cores": roofline2,
        "fraction_of_roofline_two_ranks": two["mlups"] / roofline2,
    }
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "fluid.json").write_text(json.dumps(report, indent=2) + "\n")
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
