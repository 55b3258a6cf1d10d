"""Suspension benchmark (`make bench`): the coupled step of the paper's P2 suspension at phi = 0.3
(dx = 0.4 um, tau = 1, rough walls) against the pure-fluid step of the same lattice, measured in
the same run, with the split of the coupled step from the PETSc log events (coverage, the rows
solids cover, the rows they do not, forces, DEM, exchange, halo). Each figure is the median of
RUNS runs; writes bench/results/psm.json.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
from pathlib import Path

import h5py
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import REPO, timed_run  # noqa: E402

DX = 0.4e-6
NX, NY, NZ = (
    50,
    80,
    50,
)  # the channel: W = 32 um (80 dx; the lattice adds 2 a_w = 5 dx), X = Z = 20 um
STEPS = 150
RUNS = 3

# the scaled P2 case, on a larger lattice
SUSPENSION = {
    **yaml.safe_load((REPO / "cases" / "scaled" / "p2-phi030.yaml").read_text()),
    "name": "bench-psm",
    "domain": {"length": NX * DX, "width": NY * DX, "depth": NZ * DX},
    "run": {"steps": STEPS},
    "output": {"series_interval": 1000, "profile_interval": 100000},
}
# the same lattice of fluid alone: smooth walls at its edges, (W + 2 a_w) wide
FLUID = {
    **{k: v for k, v in SUSPENSION.items() if k not in ("particles", "dem", "walls")},
    "name": "bench-psm-fluid",
    "domain": {"length": NX * DX, "width": (NY + 5) * DX, "depth": NZ * DX},
    "walls": {"type": "smooth"},
}
PHASES = (
    "psm_coverage",
    "psm_collide",
    "collide_stream",
    "psm_forces",
    "dem_force",
    "dem_exchange",
    "halo",
    "diagnostics",
    "output",
)


def run(case: dict, ranks: int, workdir: Path) -> dict[str, float]:
    t, result = timed_run(case, ranks, workdir)
    with h5py.File(result, "r") as f:
        t["particles"] = int(f["species/count"][...].sum()) if "species" in f else 0
    return t


def median_of(case: dict, ranks: int, workdir: Path) -> dict[str, float]:
    runs = [run(case, ranks, workdir) for _ in range(RUNS)]
    keys = [k for k in runs[0] if k != "particles"]
    out = {k: statistics.median(r[k] for r in runs) for k in keys}
    out["mlups_min"] = min(r["mlups"] for r in runs)
    out["mlups_max"] = max(r["mlups"] for r in runs)
    out["particles"] = runs[0]["particles"]
    return out


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        fluid1 = median_of(FLUID, 1, work)
        coupled1 = median_of(SUSPENSION, 1, work)
        coupled2 = median_of(SUSPENSION, 2, work)
    split = {k: coupled1.get(k, 0.0) / coupled1["total"] for k in PHASES}
    report = {
        "lattice": [NX, NY + 5, NZ],
        "particles": coupled1["particles"],
        "steps": STEPS,
        "runs": RUNS,
        "fluid_one_rank_mlups": fluid1["mlups"],
        "suspension_one_rank_mlups": coupled1["mlups"],
        "suspension_one_rank_mlups_range": [coupled1["mlups_min"], coupled1["mlups_max"]],
        "suspension_over_fluid": coupled1["mlups"] / fluid1["mlups"],
        "suspension_two_ranks_mlups": coupled2["mlups"],
        "two_over_one_ranks": coupled2["mlups"] / coupled1["mlups"],
        "split_of_a_coupled_step_one_rank": split,
    }
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "psm.json").write_text(json.dumps(report, indent=2) + "\n")
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
