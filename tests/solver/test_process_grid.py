"""The process grid (DESIGN.md 3, principle 3): the lattice splits along x (at chunks of 16 nodes,
so that sums along x are the same bits), y and z; subdomains thinner than the particles' halo
take ghosts over several neighbours (LAMMPS's multi-swap borders), so a case runs on any grid
whose subdomains hold one node. The bits do not depend on the grid, and a checkpoint restarts
across grids. The grid is chosen for the smallest largest subdomain (nodes plus faces), or given
with -process_grid, and reported by -check (with max_ranks, the most ranks a case takes), the
start event and the result."""

from __future__ import annotations

import json
import math
import os
import subprocess

import h5py
import numpy as np
import pytest

from conftest import MPI_ENV, REPO, SOLVER, datasets, run_case
from dem_cases import check, dry_case
from suspension_cases import A_LARGE, dense_suspension

DX = 0.4e-6
HALO = (2 * A_LARGE + DX) / DX  # nodes: contact reach of the largest pair plus a node of coverage
# rank count: grid, splitting x, y and z alike
GRIDS = {
    1: [1, 1, 1],
    2: [2, 1, 1],
    3: [1, 3, 1],
    4: [2, 2, 1],
    6: [2, 1, 3],
    8: [1, 4, 2],
    12: [2, 2, 3],
}
RANKS = tuple(GRIDS)
CHUNK = 16  # nodes: x splits at multiples of it


def parts(n: int, p: int) -> list[int]:
    """PETSc's split of n nodes into p parts: the first n % p one node longer."""
    return [n // p + (1 if k < n % p else 0) for k in range(p)]


def thickest(n: int, p: int, grain: int = 1) -> int:
    units = -(-n // grain)
    return min(n, grain * -(-units // p))


def workable(n: int, p: int, grain: int, periodic: bool, halo: float) -> bool:
    """p parts of n nodes at the grain: a node each, and along a periodic length split in two or
    more, the halo beyond the thickest part (else a particle comes back to its rank as a ghost)."""
    if p < 1 or p > -(-n // grain):
        return False
    return halo == 0 or not periodic or p == 1 or n - thickest(n, p, grain) >= halo


def best_grid(
    n: tuple[int, int, int], size: int, halo: float, periodic_y: bool = False
) -> list[int]:
    """The grid whose largest subdomain has the fewest nodes plus faces; on a tie the fewest ranks
    along x, then y."""
    best = None
    for px in range(1, size + 1):
        for py in range(1, size + 1):
            if size % (px * py):
                continue
            pz = size // (px * py)
            ok = (
                workable(n[0], px, CHUNK, True, halo)
                and workable(n[1], py, 1, periodic_y, halo)
                and workable(n[2], pz, 1, True, halo)
            )
            if not ok:
                continue
            lx, ly, lz = thickest(n[0], px, CHUNK), thickest(n[1], py), thickest(n[2], pz)
            cost = lx * ly * lz + ly * lz + lx * lz + lx * ly
            if best is None or cost < best[0]:
                best = (cost, [px, py, pz])
    assert best
    return best[1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for ranks, grid in GRIDS.items():
        args = ("-process_grid", ",".join(map(str, grid)))
        run = run_case(
            dense_suspension(),
            tmp_path_factory.mktemp(f"r{ranks}"),
            ranks=ranks,
            args=args,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        start = run.events()[0]
        with h5py.File(run.result, "r") as f:
            attr = list(f.attrs["process_grid"])
        out[ranks] = (start, attr, datasets(run.result))
    return out


@pytest.mark.parametrize("ranks", RANKS[1:])
def test_bitwise_identical_on_every_grid(runs, ranks):
    one, many = runs[1][2], runs[ranks][2]
    assert sorted(one) == sorted(many)
    for name in one:
        assert np.array_equal(one[name], many[name]), f"{name} differs on {ranks} ranks"


def test_grids_split_x_y_and_z_thinner_than_the_halo(runs):
    """Each run names its grid (start event and result); x splits at a chunk edge, and the grids of
    8 and 12 ranks cut y and z into parts thinner than the halo: ghosts come from two subdomains
    deep."""
    ny, nz = 35, 20
    for ranks, (start, attr, _) in runs.items():
        assert start["process_grid"] == attr == GRIDS[ranks], ranks
        assert start["nodes"] == [32, ny, nz]
    assert min(parts(ny, GRIDS[8][1])) < HALO and min(parts(nz, GRIDS[12][2])) < HALO
    d = runs[1][2]
    assert d["snapshots/particles/position"].shape[1] >= 30 and d["series/contacts"].max() > 0
    assert np.all(d["series/momentum_error"] < 1e-10)


def test_the_chosen_grid_is_the_one_of_least_cost(tmp_path):
    """Without -process_grid the solver picks the grid an independent search picks, x included."""
    case = dense_suspension()
    for ranks in (2, 4, 6, 8, 12, 16, 24):
        code, report, err = check(case, tmp_path, ranks=1, args=("-check_ranks", str(ranks)))
        assert code == 0, err
        assert report["process_grid"] == best_grid((32, 35, 20), ranks, HALO), ranks


def test_bitwise_on_subdomains_a_third_of_the_halo(tmp_path):
    """48 ranks (1 x 8 x 6) cut y and z into parts of 4 and 3 nodes under a halo of 9: ghosts come
    from three subdomains deep, and the coverage and contacts need them (with ghosts from the next
    subdomain only, C, C_j and the profiles differ here; they do not on 8 or 12 ranks)."""
    case = dense_suspension()
    case["run"]["steps"] = 60
    one = run_case(case, tmp_path / "r1")
    many = run_case(case, tmp_path / "r48", ranks=48, args=("-process_grid", "1,8,6"), timeout=300)
    assert one.returncode == 0 and many.returncode == 0, many.stderr
    _, py, pz = many.events()[0]["process_grid"]
    assert max(parts(35, py)) <= 5 and max(parts(20, pz)) <= 4, (py, pz)
    a, b = datasets(one.result), datasets(many.result)
    assert sorted(a) == sorted(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_checkpoint_restarts_across_grids_bitwise(tmp_path, runs):
    """Stopped at 120 on 12 ranks (2 x 2 x 3), continued from the checkpoint after the odd step 75
    (the fluid's ghosts then hold populations) on 8 (1 x 4 x 2): every dataset as the run on one
    rank that never stopped."""
    case = dense_suspension(checkpoint_interval=75)
    stopped = run_case(
        case, tmp_path, ranks=12, args=("-run_steps", "120", "-process_grid", "2,2,3"), timeout=300
    )
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r") as f:
        assert f.attrs["step"] == 75
    resumed = run_case(
        case,
        tmp_path,
        ranks=8,
        args=("-restart", str(checkpoint), "-process_grid", "1,4,2"),
        timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    got, ref = datasets(resumed.result), runs[1][2]
    assert sorted(got) == sorted(ref)
    for name in ref:
        assert np.array_equal(ref[name], got[name]), name


def test_dry_scene_on_subdomains_thinner_than_the_halo(tmp_path):
    """A dry packing falling across 4 x 1 subdomains of 5 nodes, under a halo of 6 (a = 1 um,
    dx = 0.4 um: 2 a / dx + 1), once refused: the same bits as on one rank."""
    case = dry_case(
        8e-6,
        8e-6,
        4.4e-6,
        walls="smooth",
        volume_fraction=0.2,
        psd={"type": "monodisperse", "radius": 1e-6},
    )
    case["particles"]["gravity"] = [2000.0, -4000.0, 3000.0]
    case["dem"].update(dt=1e-8, check_exchange=True)
    case["run"]["steps"] = 1500
    case["output"] = {"series_interval": 50, "snapshot_interval": 500}
    one = run_case(case, tmp_path / "r1")
    four = run_case(case, tmp_path / "r4", ranks=4)
    assert one.returncode == 0 and four.returncode == 0, four.stderr
    assert four.events()[0]["process_grid"] == [1, 4, 1]
    a, b = datasets(one.result), datasets(four.result)
    assert sorted(a) == sorted(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    assert a["series/contacts"].max() > 0


def test_periodic_length_too_short_to_split_is_refused(tmp_path):
    """Split in two, a periodic length of 11 nodes leaves 5 beyond its thicker part, less than the
    halo of 6: a particle would come back to its own rank as another's ghost. No grid of 2 ranks
    works (y and z both periodic, x of 20 nodes in two chunks of 16 leaving 4), and the refusal
    says so, with the limit and what does work."""
    case = dry_case(
        8e-6,
        4.4e-6,
        4.4e-6,
        walls="none",
        volume_fraction=0.1,
        psd={"type": "monodisperse", "radius": 1e-6},
    )
    code, report, err = check(case, tmp_path, ranks=2)
    assert code == 2, err
    message = report["errors"][0]
    assert message.startswith(
        "ranks = 2: the 20 x 11 x 11 nodes cannot be split into 2 subdomains of at least one node "
        "(x in chunks of 16)"
    ), message
    assert "keeps the DEM halo of 6 nodes (2 a_max + dx) beyond its thickest subdomain" in message
    assert "the largest workable rank count below it is 1 (at most 121 in all)" in message


@pytest.mark.parametrize(
    ("grid", "says"),
    [
        (
            "2,2",
            "-process_grid = 2,2: give three whole numbers of ranks at least 1, along x, y and z: "
            "px,py,pz",
        ),
        ("1,0,4", "-process_grid = 1,0,4: give three whole numbers"),
        ("2,2,2x", "-process_grid = 2,2,2x: give three whole numbers"),
        ("1,2,1", "-process_grid = 1,2,1: 2 ranks, not the 4 of the run"),
        (
            "4,1,1",
            "-process_grid = 4,1,1: 4 ranks along x do not split its 32 nodes into parts of a "
            "node at least (x in chunks of 16), a periodic length split in two or more keeping "
            "the particles' halo of 9 nodes beyond its thickest part; at most 2",
        ),
        ("1,1,20", "-process_grid = 1,1,20: 20 ranks, not the 4 of the run"),
    ],
)
def test_a_grid_that_does_not_fit_is_refused(tmp_path, grid, says):
    """4 x 1 x 1 cuts x, 32 nodes in chunks of 16, into more parts than its 2 chunks; the others
    are not three counts of ranks, or not as many ranks as the run has."""
    code, report, err = check(
        dense_suspension(), tmp_path, ranks=1, args=("-check_ranks", "4", "-process_grid", grid)
    )
    assert code == 2, err
    assert any(says in e for e in report["errors"]), report["errors"]


def test_check_for_a_rank_count_from_one_process(tmp_path):
    """-check -check_ranks N gives the grid for N ranks without starting them; the paper's P2
    takes at least 512 ranks (a node per part, x in chunks of 16, and more than the halo beyond
    the thickest part of x and z)."""
    path = REPO / "cases" / "paper" / "3.1-psd" / "p2-phi030-g2.yaml"

    def report(*args: str) -> dict:
        proc = subprocess.run(
            [str(SOLVER), str(path), "-check", *args],
            env={**os.environ, **MPI_ENV},
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        return json.loads(proc.stdout.splitlines()[0])

    one = report()
    ny, nz = one["ny_lattice"], one["lattice"]["nz"]
    halo = (2 * 3.9e-6 + 0.4e-6) / 0.4e-6
    assert one["process_grid"] == [1, 1, 1]
    # z is periodic: P parts workable while nz - ceil(nz / P) >= halo; y has walls
    pz_max = max(p for p in range(1, nz + 1) if p == 1 or nz - math.ceil(nz / p) >= halo)
    px_max = max(
        p for p in range(1, 160 // CHUNK + 1) if p == 1 or 160 - thickest(160, p, CHUNK) >= halo
    )
    assert one["max_ranks"] == px_max * ny * pz_max >= 512
    many = report("-check_ranks", "512")
    assert many["ok"] and many["process_grid"] == best_grid((160, ny, nz), 512, halo)
    too_many = report("-check_ranks", str(one["max_ranks"] + 1))
    assert not too_many["ok"] and f"(at most {one['max_ranks']} in all)" in too_many["errors"][0]
    assert (
        "-check_ranks = 0: the ranks to check for must be at least 1"
        in report("-check_ranks", "0")["errors"]
    )


def clear_fluid(walls: str) -> dict:
    """48 x 24 x 12 nodes, three chunks along x: a channel driven between smooth walls, or a
    decaying shear wave with y periodic."""
    case = {
        "name": f"grid-fluid-{walls}",
        "domain": {"length": 48 * DX, "width": 24 * DX, "depth": 12 * DX},
        "lattice": {"dx": DX, "tau": 0.8},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e5},
        "walls": {"type": walls},
        "run": {"steps": 300},
        "output": {
            "series_interval": 20,
            "profile_interval": 100,
            "profile_bins": 12,
            "snapshot_interval": 150,
            "checkpoint_interval": 75,
        },
    }
    if walls == "none":
        case["fluid"].update(
            pressure_gradient=0.0,
            initial={"type": "shear_wave", "amplitude": 2.0e-3, "wavenumber": 2},
        )
    return case


@pytest.mark.parametrize("walls", ["smooth", "none"])
def test_clear_fluid_bitwise_on_grids_that_split_x(tmp_path, walls):
    """The fluid's halo along x (fill x, y, z; fold z, y, x), its sums in chunks along x and the
    walls' impulse: every dataset as on one rank, for grids of 2 to 8 ranks that split x, and
    continued from the checkpoint after step 75 (odd: the ghosts hold populations) on another."""
    case = clear_fluid(walls)
    ref = run_case(case, tmp_path / "r1")
    assert ref.returncode == 0, ref.stderr
    want = datasets(ref.result)
    assert np.max(np.abs(want["profiles/velocity"])) > 0
    for grid in ("2,1,1", "3,2,1", "2,2,2"):
        ranks = math.prod(int(g) for g in grid.split(","))
        run = run_case(case, tmp_path / grid, ranks=ranks, args=("-process_grid", grid))
        assert run.returncode == 0, run.stderr
        got = datasets(run.result)
        assert sorted(got) == sorted(want)
        for name in want:
            assert np.array_equal(want[name], got[name]), f"{name} differs on {grid}"
    stopped = run_case(
        case, tmp_path / "stop", ranks=3, args=("-run_steps", "100", "-process_grid", "3,1,1")
    )
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "stop" / "case.h5.checkpoint.h5"
    resumed = run_case(
        case,
        tmp_path / "stop",
        ranks=4,
        args=("-restart", str(checkpoint), "-process_grid", "2,2,1"),
    )
    assert resumed.returncode == 0, resumed.stderr
    got = datasets(resumed.result)
    for name in want:
        assert np.array_equal(want[name], got[name]), f"{name} differs after the restart"


def test_the_solver_counts_what_it_sends(tmp_path):
    """/timing counts the messages and bytes a step sends to other ranks: on 3 x 1 x 1 the channel
    (smooth walls: no y neighbour; z periodic on one rank: a copy, no message) sends each step one
    plane of its 24 x 12 nodes to each x neighbour, the 9 populations crossing it (fill or fold),
    2 x 24 x 12 x 9 x 8 bytes."""
    case = clear_fluid("smooth")
    case["run"]["steps"] = 40
    run = run_case(case, tmp_path, ranks=3, args=("-process_grid", "3,1,1"))
    assert run.returncode == 0, run.stderr
    with h5py.File(run.result, "r") as f:
        t = dict(f["timing"].attrs)
    assert t["fluid_messages"] == 2 and t["fluid_bytes"] == 2 * 24 * 12 * 9 * 8
    assert t["particle_messages"] == 0 and t["reductions"] > 0
