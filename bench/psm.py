"""Suspension benchmark (`make bench`): the coupled step of the paper's P2 suspension at phi = 0.3
(dx = 0.4 um, tau = 1, rough walls) against the pure-fluid step of the same lattice, with the
split of the coupled step from the PETSc log events (coverage, the rows solids cover, the rows
they do not, forces, DEM, exchange, halo). The host's speed moves by a quarter within minutes, so
the runs go in ROUNDS rounds of back-to-back runs (the fluid and the suspension on one rank, each
on two), and each ratio is the median of the rounds' own ratios; the speeds are the medians of
the rounds. Writes bench/results/psm.json.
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
ROUNDS = 5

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


def median(values: list[float]) -> float:
    return statistics.median(values)


def ratios(top: list[float], bottom: list[float]) -> list[float]:
    """Each round's own ratio."""
    return [t / b for t, b in zip(top, bottom, strict=True)]


def main() -> int:
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for _ in range(ROUNDS):  # back to back, so that each round's ratios see one host speed
            rounds.append(
                {
                    "fluid1": run(FLUID, 1, work),
                    "coupled1": run(SUSPENSION, 1, work),
                    "fluid2": run(FLUID, 2, work),
                    "coupled2": run(SUSPENSION, 2, work),
                }
            )
    mlups = {key: [r[key]["mlups"] for r in rounds] for key in rounds[0]}
    coupled1 = {k: median([r["coupled1"].get(k, 0.0) for r in rounds]) for k in (*PHASES, "total")}
    split = {k: coupled1[k] / coupled1["total"] for k in PHASES}
    over_fluid = ratios(mlups["coupled1"], mlups["fluid1"])
    report = {
        "lattice": [NX, NY + 5, NZ],
        "particles": rounds[0]["coupled1"]["particles"],
        "steps": STEPS,
        "rounds": ROUNDS,
        "fluid_one_rank_mlups": median(mlups["fluid1"]),
        "suspension_one_rank_mlups": median(mlups["coupled1"]),
        "suspension_one_rank_mlups_range": [min(mlups["coupled1"]), max(mlups["coupled1"])],
        "suspension_over_fluid": median(over_fluid),
        "suspension_over_fluid_range": [min(over_fluid), max(over_fluid)],
        "suspension_two_ranks_mlups": median(mlups["coupled2"]),
        "two_over_one_ranks": median(ratios(mlups["coupled2"], mlups["coupled1"])),
        "fluid_two_over_one_ranks": median(ratios(mlups["fluid2"], mlups["fluid1"])),
        "coverage_reused": rounds[0]["coupled1"].get("psm_coverage_reused", 0.0),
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
