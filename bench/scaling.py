"""Scaling report (`make bench`): what the paper's P2 case (cases/paper/3.1-psd/p2-phi030-g2.yaml,
160 x 255 x 95 nodes) costs per step on 1 to 4096 ranks.

Measured on this host:
- the one-rank cost per lattice node of each phase of the coupled step, on bench/psm.py's P2 at
  phi = 0.3 between rough walls (50 x 85 x 50 nodes);
- the messages and bytes per step that the solver counts as it sends them (result /timing:
  fluid_messages, fluid_bytes, particle_messages, particle_bytes, reductions; the rank that sent
  the most), on grids of 2 to 12 ranks of that case (oversubscribed: counts, not times).

Model (labelled so in the output):
- the fluid halo of every rank from its subdomain's faces, as fluid.c exchanges them (9
  populations per face node, planes spanning the ghosts of the dimensions exchanged before them,
  no message to a wall or to itself). It must equal the solver's counts on the measured grids.
- the particles' traffic from the swaps a rank makes (decomposition.h: as many per side as the
  halo spans subdomains) and the ghosts its halo shell holds at the case's number density, each
  with a constant per swap and per ghost fitted to the measured grids (reported with its spread);
- time per step: the largest subdomain's nodes times the one-rank cost per node (phases other
  than the exchanges), plus, for the rank that sends the most, a latency per message and its
  bytes over the link bandwidth, plus 2 log2(P) latencies per reduction; NETWORK below.

Writes bench/results/scaling.json and prints a table.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import yaml

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import ENV, REPO, SOLVER, timed_run  # noqa: E402
from psm import FLUID, SUSPENSION  # noqa: E402  (the cases bench/psm.py measures)

PAPER = REPO / "cases" / "paper" / "3.1-psd" / "p2-phi030-g2.yaml"
NETWORK = {
    "bandwidth_bytes_per_s": 100e9 / 8,
    "latency_s": 2e-6,
    "name": "100 Gb/s links, 2 us latency",
}
CHUNK = 16  # nodes: x splits at multiples of it (solver/src/exactint.h)
COUNT_GRIDS = [
    "1,2,1",
    "1,2,2",
    "1,4,2",
    "1,3,4",
]  # the suspension's 50 nodes along x are too few to split: 18 < 20.5 of halo
FLUID_GRIDS = ["2,1,1", "2,2,2", "3,2,1"]  # the fluid alone on the same lattice splits x
COUNT_STEPS = 30
TIME_STEPS = 100
RANKS = [1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096]
COMPUTE = (
    "psm_coverage",
    "psm_collide",
    "collide_stream",
    "psm_forces",
    "dem_force",
    "diagnostics",
)


def run(case: dict, ranks: int, workdir: Path, *args: str) -> dict:
    stem = f"r{ranks}-{'-'.join(a.replace(',', 'x') for a in args)}"
    t, result = timed_run(case, ranks, workdir, *args, output=stem, bind=False)
    with h5py.File(result, "r") as f:
        t["nodes"] = [int(f["lattice"].attrs[k]) for k in ("nx", "ny", "nz")]
        start = f.attrs["case"]
    t["case"] = yaml.safe_load(start)
    return t


def check(path: Path, ranks: int) -> dict:
    proc = subprocess.run(
        [str(SOLVER), str(path), "-check", "-check_ranks", str(ranks)],
        env=ENV,
        capture_output=True,
        text=True,
        check=False,
    )
    return json.loads(proc.stdout.splitlines()[0])


def edges(n: int, p: int, grain: int) -> list[int]:
    units = -(-n // grain)
    return [min(n, grain * (k * (units // p) + min(k, units % p))) for k in range(p + 1)]


def hops(edge: list[int], periodic: bool, halo: float) -> int:
    p = len(edge) - 1
    if not periodic and p == 1:
        return 0
    best = 0
    for j in range(p):
        for step in (-1, 1):
            covered, h, k = 0.0, 0, j
            while True:
                k += step
                if k < 0 or k >= p:
                    if not periodic:
                        break
                    k %= p
                if covered >= halo:
                    break
                h += 1
                covered += edge[k + 1] - edge[k]
            best = max(best, h)
    return best


def fluid_halo(n: list[int], grid: list[int], walls: bool) -> tuple[float, float]:
    """Messages and bytes per step of the rank that sends the most: fill before even steps, fold
    before odd ones (fluid.c ExchangeFace), averaged over the two."""
    cuts = [edges(n[d], grid[d], CHUNK if d == 0 else 1) for d in range(3)]
    split_x = grid[0] > 1
    most_m = most_b = 0.0
    for i in range(grid[0]):
        for j in range(grid[1]):
            for k in range(grid[2]):
                idx = (i, j, k)
                size = [cuts[d][idx[d] + 1] - cuts[d][idx[d]] for d in range(3)]
                lower, upper = walls and j == 0, walls and j == grid[1] - 1
                msgs = byts = 0.0
                for kind in ("fill", "fold"):
                    dims = [0, 1, 2] if split_x else [1, 2]
                    for d in dims:
                        if grid[d] == 1:
                            continue  # periodic onto itself (a copy), or walls on both sides
                        ext = []
                        for e in range(3):
                            if e == d:
                                continue
                            spans = e < d if kind == "fill" else e < d and (e == 1 or split_x)
                            lo, hi = (-1, size[e] + 1) if spans else (0, size[e])
                            if kind == "fold" and d == 2 and e == 1:
                                lo = 0 if lower else lo
                                hi = size[1] if upper else hi
                            ext.append(hi - lo)
                        sides = 2 if d != 1 or not walls else (not lower) + (not upper)
                        msgs += sides / 2
                        byts += sides * 9 * 8 * ext[0] * ext[1] / 2
                most_m, most_b = max(most_m, msgs), max(most_b, byts)
    return most_m, most_b


def particle_shape(
    n: list[int], grid: list[int], walls: bool, halo: float, density: float
) -> tuple[float, float]:
    """The busiest rank's swaps with other ranks, and the ghosts other ranks send it: the particles
    of its halo shell beyond the faces it shares with them (the thickest subdomain; across walls
    the shell stops at the channel)."""
    periodic = [True, not walls, True]
    cuts = [edges(n[d], grid[d], CHUNK if d == 0 else 1) for d in range(3)]
    h = [hops(cuts[d], periodic[d], halo) for d in range(3)]
    swaps = sum(2 * h[d] for d in range(3) if grid[d] > 1)
    size = [max(cuts[d][q + 1] - cuts[d][q] for q in range(grid[d])) for d in range(3)]
    reach = [
        min(size[d] + 2 * halo, n[d]) if d == 1 and walls else size[d] + 2 * halo for d in range(3)
    ]
    own = [
        reach[d] if grid[d] == 1 else size[d] for d in range(3)
    ]  # along an unsplit dimension the images are the rank's own
    ghosts = density * max(0.0, math.prod(reach) - math.prod(own))
    return swaps, ghosts


def main() -> int:
    case = SUSPENSION
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        one = [run({**case, "run": {"steps": TIME_STEPS}}, 1, work) for _ in range(3)]
        counted = {
            g: run(
                {**case, "run": {"steps": COUNT_STEPS}},
                math.prod(map(int, g.split(","))),
                work,
                "-process_grid",
                g,
            )
            for g in COUNT_GRIDS
        }
        fluid_counted = {
            g: run(
                {**FLUID, "run": {"steps": COUNT_STEPS}},
                math.prod(map(int, g.split(","))),
                work,
                "-process_grid",
                g,
            )
            for g in FLUID_GRIDS
        }
        case_path = work / "bench.yaml"
        case_path.write_text(yaml.safe_dump(case))
        bench_check = check(case_path, 1)
    n_bench = [
        bench_check["lattice"]["nx"],
        bench_check["ny_lattice"],
        bench_check["lattice"]["nz"],
    ]
    nodes_bench = math.prod(n_bench)
    per_node = {
        k: statistics.median(r.get(k, 0.0) for r in one) / (nodes_bench * TIME_STEPS)
        for k in (*COMPUTE, "halo", "dem_exchange", "output", "total")
    }
    # what the step costs a node apart from the exchanges (modelled) and the output (not per step)
    compute_per_node = (
        per_node["total"] - per_node["halo"] - per_node["dem_exchange"] - per_node["output"]
    )
    halo_b = (2 * max(bench_check["species"]["radius"]) + 0.4e-6) / 0.4e-6
    density_b = bench_check["particle_count"] / (n_bench[0] * (n_bench[1] - 5) * n_bench[2])

    # the counts against the model on the grids measured
    rows, per_swap, per_ghost = [], [], []
    for g, t in counted.items():
        grid = [int(v) for v in g.split(",")]
        fm, fb = fluid_halo(n_bench, grid, True)
        swaps, ghosts = particle_shape(n_bench, grid, True, halo_b, density_b)
        rows.append(
            {
                "grid": grid,
                "fluid_messages": t["fluid_messages"],
                "fluid_messages_model": fm,
                "fluid_bytes": t["fluid_bytes"],
                "fluid_bytes_model": fb,
                "particle_messages": t["particle_messages"],
                "particle_bytes": t["particle_bytes"],
                "reductions": t["reductions"],
                "swaps": swaps,
                "ghosts_model": ghosts,
            }
        )
        if swaps:
            per_swap.append(t["particle_messages"] / swaps)
        if ghosts:
            per_ghost.append(t["particle_bytes"] / ghosts)
    fluid_rows = []
    for g, t in fluid_counted.items():
        grid = [int(v) for v in g.split(",")]
        fm, fb = fluid_halo(t["nodes"], grid, True)
        fluid_rows.append(
            {
                "grid": grid,
                "fluid_messages": t["fluid_messages"],
                "fluid_messages_model": fm,
                "fluid_bytes": t["fluid_bytes"],
                "fluid_bytes_model": fb,
            }
        )
    msg_per_swap, bytes_per_ghost = statistics.median(per_swap), statistics.median(per_ghost)
    reductions = statistics.median(t["reductions"] for t in counted.values())

    # the paper's P2 on 1 to 4096 ranks (model)
    paper = check(PAPER, 1)
    n_paper = [paper["lattice"]["nx"], paper["ny_lattice"], paper["lattice"]["nz"]]
    halo_p = (2 * max(paper["species"]["radius"]) + 0.4e-6) / 0.4e-6
    density_p = paper["particle_count"] / (n_paper[0] * (n_paper[1] - 5) * n_paper[2])
    t1 = math.prod(n_paper) * compute_per_node
    net, table = NETWORK, []
    for ranks in RANKS:
        grid = check(PAPER, ranks)["process_grid"]
        fm, fb = fluid_halo(n_paper, grid, True)
        swaps, ghosts = particle_shape(n_paper, grid, True, halo_p, density_p)
        pm, pb = swaps * msg_per_swap, ghosts * bytes_per_ghost
        largest = math.prod(
            max(b - a for a, b in zip(e, e[1:], strict=False))
            for e in (edges(n_paper[d], grid[d], CHUNK if d == 0 else 1) for d in range(3))
        )
        t_compute = largest * compute_per_node
        t_comm = (
            (fm + pm) * net["latency_s"]
            + (fb + pb) / net["bandwidth_bytes_per_s"]
            + (reductions * 2 * math.log2(ranks) * net["latency_s"] if ranks > 1 else 0)
        )
        t = t_compute + t_comm
        table.append(
            {
                "ranks": ranks,
                "grid": grid,
                "largest_subdomain_nodes": largest,
                "fluid_messages": fm,
                "fluid_bytes": fb,
                "particle_messages": pm,
                "particle_bytes": pb,
                "seconds_per_step": t,
                "compute_share": t_compute / t,
                "efficiency": t1 / (ranks * t),
                "hours_per_case": t * paper["steps"] / 3600,
            }
        )
    report = {
        "host": os.uname().nodename,
        "cpu": cpu_name(),
        "date": __import__("datetime").date.today().isoformat(),
        "measured": {
            "case": "bench/psm.py's P2, phi 0.3, rough walls",
            "lattice": n_bench,
            "particles": bench_check["particle_count"],
            "one_rank_seconds_per_node_step": per_node,
            "counted_grids": rows,
            "counted_fluid_grids": fluid_rows,
            "messages_per_swap": msg_per_swap,
            "bytes_per_ghost": bytes_per_ghost,
            "reductions_per_step": reductions,
        },
        "model": {
            "case": str(PAPER.relative_to(REPO)),
            "lattice": n_paper,
            "steps": paper["steps"],
            "network": net["name"],
            "one_rank_seconds_per_step": t1,
            "ranks": table,
        },
    }
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "scaling.json").write_text(json.dumps(report, indent=2) + "\n")
    print(render(report))
    return 0


def cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def render(r: dict) -> str:
    m = r["measured"]
    lines = [
        f"scaling report, {r['cpu']}, {r['date']}",
        "",
        "counted by the solver (per step, busiest rank) against the model:",
        "| grid | fluid messages | model | fluid bytes | model | particle messages | particle "
        "bytes | reductions |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in m["counted_grids"] + m["counted_fluid_grids"]:
        lines.append(
            f"| {'x'.join(map(str, row['grid']))} | {row['fluid_messages']:.1f} | "
            f"{row['fluid_messages_model']:.1f} | {row['fluid_bytes']:.0f} | "
            f"{row['fluid_bytes_model']:.0f} | {row.get('particle_messages', 0):.1f} | "
            f"{row.get('particle_bytes', 0):.0f} | {row.get('reductions', 0):.2f} |"
        )
    lines += [
        "",
        f"model ({r['model']['network']}), {r['model']['case']}: one rank "
        f"{r['model']['one_rank_seconds_per_step'] * 1e3:.1f} ms per step",
        "| ranks | grid | largest subdomain | s per step | compute share | efficiency | hours per "
        "case |",
        "|---:|---|---:|---:|---:|---:|---:|",
    ]
    for row in r["model"]["ranks"]:
        lines.append(
            f"| {row['ranks']} | {'x'.join(map(str, row['grid']))} | "
            f"{row['largest_subdomain_nodes']} | {row['seconds_per_step']:.3g} | "
            f"{row['compute_share']:.2f} | {row['efficiency']:.2f} | {row['hours_per_case']:.1f} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
