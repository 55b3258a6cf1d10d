"""Fluid benchmark (`make bench`, issue 13): MLUPS of the D3Q27 step against the limits of the same
machine and the peers a user would pick, every figure measured in this run, RUNS times each
(minimum, median, maximum).

- The case: 96^3 nodes, fully periodic, tau = 1, forced (Guo), one rank and two; and a 128 x 128 x
  64 channel between smooth walls (bounce-back in the halo), one rank and two.
- The copy limit: bench/pattern.c, the kernel's memory pattern without its arithmetic (the AA
  pattern: 27 rows read and written back in place, on the solver's padded layout), one core and
  two at once; and beside it the pattern the solver had before issue 13 (27 rows pulled into a
  block buffer and streamed out into 27 others), the reference the issue measured against.
  STREAM copy and triad (bench/stream.c) are reported too: they understate what 27 or 54
  concurrent streams reach.
- The peers: lbmpy and Palabos on the same periodic case (bench/peers/peers.py).
- What the coupling costs a clear fluid: the periodic case on one rank, run by turns with the
  solver and with solver/build/fluid-only/lbdem, the same sources with the PSM's pass and covered
  nodes compiled out of the fluid's step (issue 9).

Ratios are medians over medians, and the one-rank ratio to the copy limit also the median of
RUNS back-to-back pairs (the host's other tenants move a figure by up to a quarter between
minutes). Writes bench/results/fluid.json.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REPO, SOLVER, timed_run  # noqa: E402

STREAM = REPO / "solver" / "build" / "stream"
PATTERN = REPO / "solver" / "build" / "pattern"
FLUID_ONLY = REPO / "solver" / "build" / "fluid-only" / "lbdem"
BYTES_PER_UPDATE = 27 * 2 * 8
RUNS = int(os.environ.get("LBDEM_BENCH_RUNS", "5"))
DX = 0.4e-6

PERIODIC = {  # the case: 0.8 GB of populations, far beyond the caches
    "name": "bench-fluid-periodic",
    "domain": {"length": 96 * DX, "width": 96 * DX, "depth": 96 * DX},
    "lattice": {"dx": DX, "tau": 1.0},
    "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e6},
    "walls": {"type": "none"},
    "run": {"steps": 200},
    "output": {"series_interval": 1000, "profile_interval": 100000},
}
CHANNEL = {
    **PERIODIC,
    "name": "bench-fluid-channel",
    "domain": {"length": 128 * DX, "width": 128 * DX, "depth": 64 * DX},
    "walls": {"type": "smooth"},
    "run": {"steps": 120},
}


def spread(values: list[float]) -> dict[str, float]:
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def copy_limit(cores: int, pattern: str = "aa") -> dict[str, float]:
    """MLUPS of a memory pattern alone: one process per core, pinned, their rates summed."""
    rates = []
    for _ in range(RUNS):
        procs = [
            subprocess.Popen(
                ["taskset", "-c", str(c), str(PATTERN), "96", pattern],
                stdout=subprocess.PIPE,
                text=True,
            )
            for c in range(cores)
        ]
        rates.append(sum(json.loads(p.communicate()[0])["mlups"] for p in procs))
    return spread(rates)


def paired_one_rank(workdir: Path) -> dict[str, dict[str, float]]:
    """The one-rank ratio over the same minutes: RUNS pairs, each the AA copy limit on one core
    and the periodic case on one rank back to back, so that the host's other tenants weigh on
    both alike; min / median / max of the pairs' ratios."""
    pairs: dict[str, list[float]] = {"copy_limit": [], "one_rank": [], "ratio": []}
    for _ in range(RUNS):
        out = subprocess.run(
            ["taskset", "-c", "0", str(PATTERN), "96", "aa"],
            capture_output=True,
            text=True,
            check=True,
        )
        limit = json.loads(out.stdout)["mlups"]
        mlups = fluid_run(PERIODIC, 1, workdir)["mlups"]
        pairs["copy_limit"].append(limit)
        pairs["one_rank"].append(mlups)
        pairs["ratio"].append(mlups / limit)
    return {k: spread(v) for k, v in pairs.items()}


def stream() -> dict[str, dict[str, float]]:
    runs = [
        json.loads(
            subprocess.run(
                ["taskset", "-c", "0", str(STREAM)], capture_output=True, text=True, check=True
            ).stdout
        )
        for _ in range(3)
    ]
    return {k: spread([r[k] for r in runs]) for k in ("copy_GBps", "triad_GBps")}


def fluid_run(case: dict, ranks: int, workdir: Path, solver: Path = SOLVER) -> dict[str, float]:
    t, result = timed_run(case, ranks, workdir, solver=solver)
    with h5py.File(result, "r") as f:
        nodes = int(f["lattice"].attrs["nx"] * f["lattice"].attrs["ny"] * f["lattice"].attrs["nz"])
    return {
        "mlups": t["mlups"],
        "kernel_mlups": nodes * case["run"]["steps"] / t["collide_stream"] / 1e6,
        "halo_fraction": t["halo"] / t["total"],
    }


def fluid(case: dict, ranks: int, workdir: Path) -> dict[str, dict[str, float]]:
    runs = [fluid_run(case, ranks, workdir) for _ in range(RUNS)]
    return {k: spread([r[k] for r in runs]) for k in runs[0]}


def coupling_cost(workdir: Path) -> dict[str, dict[str, float]]:
    """The periodic case on one rank, by turns with and without the coupling compiled in."""
    runs: dict[str, list[float]] = {"with_coupling": [], "fluid_only_build": []}
    for _ in range(RUNS):
        runs["with_coupling"].append(fluid_run(PERIODIC, 1, workdir)["mlups"])
        runs["fluid_only_build"].append(fluid_run(PERIODIC, 1, workdir, FLUID_ONLY)["mlups"])
    return {k: spread(v) for k, v in runs.items()}


def peers() -> dict:
    sys.path.insert(0, str(REPO / "bench" / "peers"))
    try:
        import peers as peer_codes  # noqa: PLC0415 (bench/peers/peers.py, beside this file's folder)
    except ImportError as e:
        return {"error": f"bench/peers/peers.py: {e}"}
    return peer_codes.measure(repeats=RUNS)


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        report = {
            "runs": RUNS,
            "machine": subprocess.run(
                ["sh", "-c", "lscpu | sed -n 's/^Model name: *//p'"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip(),
            "stream_one_core": stream(),
            "copy_limit_mlups": {
                "one_core": copy_limit(1),
                "two_cores": copy_limit(2),
                "pull_one_core": copy_limit(1, "pull"),
                "pull_two_cores": copy_limit(2, "pull"),
            },
            "periodic_96": {
                "one_rank": fluid(PERIODIC, 1, work),
                "two_ranks": fluid(PERIODIC, 2, work),
            },
            "channel_128x128x64": {
                "one_rank": fluid(CHANNEL, 1, work),
                "two_ranks": fluid(CHANNEL, 2, work),
            },
            "coupling_cost_mlups": coupling_cost(work),
            "paired_one_rank": paired_one_rank(work),
        }
    report["peers"] = peers()
    med = lambda d: d["median"]  # noqa: E731
    one, two = report["periodic_96"]["one_rank"], report["periodic_96"]["two_ranks"]
    limit1, limit2 = report["copy_limit_mlups"]["one_core"], report["copy_limit_mlups"]["two_cores"]
    report["ratios"] = {
        "one_rank_over_copy_limit": med(one["mlups"]) / med(limit1),
        "one_rank_over_copy_limit_paired": med(report["paired_one_rank"]["ratio"]),
        "one_rank_kernel_over_copy_limit": med(one["kernel_mlups"]) / med(limit1),
        "one_rank_over_pull_copy_limit": med(one["mlups"])
        / med(report["copy_limit_mlups"]["pull_one_core"]),
        "aa_copy_limit_over_pull_copy_limit": med(limit1)
        / med(report["copy_limit_mlups"]["pull_one_core"]),
        "two_ranks_over_copy_limit_two_cores": med(two["mlups"]) / med(limit2),
        "two_ranks_over_one_rank": med(two["mlups"]) / med(one["mlups"]),
        "copy_limit_two_cores_over_one": med(limit2) / med(limit1),
        "channel_two_ranks_over_one_rank": med(report["channel_128x128x64"]["two_ranks"]["mlups"])
        / med(report["channel_128x128x64"]["one_rank"]["mlups"]),
        "with_coupling_over_fluid_only_build": med(report["coupling_cost_mlups"]["with_coupling"])
        / med(report["coupling_cost_mlups"]["fluid_only_build"]),
        "copy_limit_GBps_over_stream_triad": med(limit1)
        * BYTES_PER_UPDATE
        / 1e3
        / med(report["stream_one_core"]["triad_GBps"]),
    }
    for name, peer in report["peers"].items():
        if isinstance(peer, dict) and "mlups" in peer:
            report["ratios"][f"one_rank_over_{name}"] = med(one["mlups"]) / med(peer["mlups"])
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "fluid.json").write_text(json.dumps(report, indent=2) + "\n")
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
