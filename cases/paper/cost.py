"""The cost of the paper's cases, from the solver's -check: the table of cases/README.md.

    .venv/bin/python cases/paper/cost.py [--solver solver/build/lbdem] [--mlups 12.43]

For each case under cases/paper: the lattice the solver steps (with rough walls it reaches the
wall spheres' centre planes, ny_lattice rows across), its particles, the steps -check expects
for run.length_over_width, lattice updates = nodes x steps, -check's memory estimate on one
rank, core-hours at MLUPS million lattice updates per second per core (default: the coupled
step's one-rank figure of bench/README.md, the median of three runs), the largest rank count the
solver's decomposition takes (-check's max_ranks: y and z split, a node per subdomain at least,
ghosts over several subdomains where they are thinner than the halo; cases/README.md), and the
wall-clock hours on 512 ranks if the speed per core held there (an upper bound on the speed:
the halo's share grows as subdomains thin; the most ranks, subdomains of a node or two, are a
limit of the decomposition, not a useful run).

"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
# bench/README.md: suspension, one rank, solver 0.4.0, the median of three bench/psm.py runs,
# 2026-12-16
MLUPS = 12.43


def cases() -> list[Path]:
    return sorted(HERE.rglob("*.yaml"))


def check(path: Path, *args: str, solver: Path = SOLVER) -> dict[str, Any]:
    """The -check report of a case on one rank (the exit code added as rc)."""
    proc = subprocess.run(
        [str(solver), str(path), "-check", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"},
        check=False,
    )
    line = next((s for s in proc.stdout.splitlines() if s.startswith("{")), None)
    if line is None:
        raise RuntimeError(f"{path}: no -check report (exit {proc.returncode}): {proc.stderr}")
    return {**json.loads(line), "rc": proc.returncode}


PAPER_RANKS = 512  # a cluster allocation the cost table names


def costed(path: Path, report: dict[str, Any]) -> dict[str, Any]:
    """The report a case is costed with: its own, which -check must accept."""
    if not report["ok"]:
        raise RuntimeError(f"{path}: -check refuses it: {report['errors']}")
    return report


def row(path: Path, report: dict[str, Any], mlups: float) -> dict[str, Any]:
    lat = report["lattice"]
    nodes = lat["nx"] * report["ny_lattice"] * lat["nz"]
    updates = nodes * report["steps"]
    core_hours = updates / (mlups * 1e6) / 3600
    ranks = report["max_ranks"]
    return {
        "case": path.relative_to(HERE).as_posix(),
        "lattice": f"{lat['nx']} x {report['ny_lattice']} x {lat['nz']}",
        "nodes": nodes,
        "particles": report["particle_count"],
        "steps": report["steps"],
        "updates": updates,
        "memory": report["memory_bytes"],
        "core_hours": core_hours,
        "ranks": ranks,
        "hours_512": core_hours / PAPER_RANKS if ranks >= PAPER_RANKS else None,
    }


def table(rows: list[dict[str, Any]], mlups: float) -> str:
    head = (
        "| case | lattice | nodes | particles | steps | lattice updates | memory (GB) "
        f"| core-hours at {mlups:g} MLUPS | hours on {PAPER_RANKS} ranks | most ranks |\n"
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = []
    for r in rows:
        lines.append(
            f"| `{r['case']}` | {r['lattice']} | {r['nodes'] / 1e6:.2f} M | {r['particles']} "
            f"| {r['steps'] / 1e6:.2f} M | {r['updates']:.2e} | {r['memory'] / 1e9:.2f} "
            f"| {r['core_hours']:,.0f} | "
            f"{'-' if r['hours_512'] is None else format(r['hours_512'], '.1f')} "
            f"| {r['ranks']} |"
        )
    updates, hours = sum(r["updates"] for r in rows), sum(r["core_hours"] for r in rows)
    lines.append(
        f"| all {len(rows)} | | | | | {updates:.2e} | | {hours:,.0f} | {hours / PAPER_RANKS:.0f} "
        "| |"
    )
    return head + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--solver", type=Path, default=SOLVER)
    ap.add_argument(
        "--mlups", type=float, default=MLUPS, help="million lattice updates a second per core"
    )
    a = ap.parse_args(argv)
    rows = [row(p, costed(p, check(p, solver=a.solver)), a.mlups) for p in cases()]
    sys.stdout.write(table(rows, a.mlups))
    return 0


if __name__ == "__main__":
    sys.exit(main())
