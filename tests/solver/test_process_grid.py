"""The process grid (DESIGN.md 3, principle 3): subdomains thinner than the particles' halo take
ghosts over several neighbours (LAMMPS's multi-swap borders), so a case runs on any grid whose
subdomains hold one node; the bits do not depend on the grid, and a checkpoint restarts across
grids. The grid is chosen for the least halo surface and reported by -check (with max_ranks, the
most ranks a case takes), the start event and the result."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import MPI_ENV, REPO, SOLVER, run_case
from dem_cases import check, dry_case

DX = 0.4e-6
A_SMALL, A_LARGE = 1.0e-6, 1.6e-6
HALO = (2 * A_LARGE + DX) / DX  # nodes: contact reach of the largest pair plus a node of coverage
RANKS = (1, 2, 3, 4, 6, 8, 12)
STEPS = 200


def dense_suspension(**output):
    """Bidisperse at phi 0.3 between rough walls, driven down the channel: 20 x 35 x 20 nodes (the
    lattice reaches a_w into each wall), so that 8 and 12 ranks cut subdomains thinner than the halo."""
    return {
        "name": "grid-suspension",
        "domain": {"length": 8.0e-6, "width": 12.0e-6, "depth": 8.0e-6},
        "lattice": {"dx": DX, "tau": 1.0},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e7},
        "walls": {"type": "rough"},
        "particles": {
            "density": 1000.0,
            "volume_fraction": 0.3,
            "psd": {"type": "bidisperse", "small_radius": A_SMALL, "large_radius": A_LARGE, "small_number_fraction": 0.6},
            "contact": {"young_modulus": 1.0e7, "poisson_ratio": 0.3, "restitution": 0.8, "friction": 0.5},
            "hydrodynamic_torque": True,
            "seed": 5,
        },
        "dem": {"substeps": "auto", "check_exchange": True},
        "run": {"steps": STEPS},
        "output": {"series_interval": 10, "profile_interval": 100, "profile_bins": 10, "snapshot_interval": 100, **output},
    }


def datasets(path: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[...]) if isinstance(obj, h5py.Dataset) else None)
    return {k: v for k, v in out.items() if k != "series/wall_time"}


def parts(n: int, p: int) -> list[int]:
    """PETSc's split of n nodes into p parts: the first n % p one node longer."""
    return [n // p + (1 if k < n % p else 0) for k in range(p)]


def least_surface_grid(ny: int, nz: int, size: int) -> list[int]:
    """The grid [1, py, pz] of least ny/py + nz/pz (the smaller py on a tie), every part a node at least."""
    best = None
    for py in range(1, size + 1):
        if size % py or py > ny or size // py > nz:
            continue
        s = ny / py + nz / (size // py)
        if best is None or s < best[0]:
            best = (s, [1, py, size // py])
    assert best
    return best[1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for ranks in RANKS:
        run = run_case(dense_suspension(), tmp_path_factory.mktemp(f"r{ranks}"), ranks=ranks, timeout=300)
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


def test_grids_split_y_and_z_thinner_than_the_halo(runs):
    """Each run names its grid (start event and result), the one of least halo surface, and the
    grid of 8 ranks cuts y, and that of 12 y and z, into parts thinner than the halo: ghosts come
    from two subdomains deep there."""
    ny, nz = 35, 20
    for ranks, (start, attr, _) in runs.items():
        assert start["process_grid"] == attr == least_surface_grid(ny, nz, ranks), ranks
        assert start["nodes"] == [20, ny, nz]
    _, py, pz = runs[8][0]["process_grid"]
    assert min(parts(ny, py)) < HALO and pz > 1
    _, py, pz = runs[12][0]["process_grid"]
    assert min(parts(ny, py)) < HALO and min(parts(nz, pz)) < HALO, (py, pz)
    d = runs[1][2]
    assert d["snapshots/particles/position"].shape[1] >= 20 and d["series/contacts"].max() > 0
    assert np.all(d["series/momentum_error"] < 1e-10)


def test_bitwise_on_subdomains_a_third_of_the_halo(tmp_path):
    """48 ranks (8 x 6) cut y and z into parts of 4 and 3 nodes under a halo of 9: ghosts come from
    three subdomains deep, and the coverage and contacts need them (with ghosts from the next
    subdomain only, C, C_j and the profiles differ here; they do not on 8 or 12 ranks)."""
    case = dense_suspension()
    case["run"]["steps"] = 60
    one = run_case(case, tmp_path / "r1")
    many = run_case(case, tmp_path / "r48", ranks=48, timeout=300)
    assert one.returncode == 0 and many.returncode == 0, many.stderr
    _, py, pz = many.events()[0]["process_grid"]
    assert max(parts(35, py)) <= 5 and max(parts(20, pz)) <= 4, (py, pz)
    a, b = datasets(one.result), datasets(many.result)
    assert sorted(a) == sorted(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name


def test_checkpoint_restarts_across_grids_bitwise(tmp_path, runs):
    """Stopped at 150 on 12 ranks (4 x 3), continued from the checkpoint at 100 on 8 (4 x 2):
    every dataset as the run on one rank that never stopped."""
    case = dense_suspension(checkpoint_interval=100)
    stopped = run_case(case, tmp_path, ranks=12, args=("-run_steps", "150"), timeout=300)
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r") as f:
        assert f.attrs["step"] == 100
    resumed = run_case(case, tmp_path, ranks=8, args=("-restart", str(checkpoint)), timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    got, ref = datasets(resumed.result), runs[1][2]
    assert sorted(got) == sorted(ref)
    for name in ref:
        assert np.array_equal(ref[name], got[name]), name


def test_dry_scene_on_subdomains_thinner_than_the_halo(tmp_path):
    """A dry packing falling across 4 x 1 subdomains of 5 nodes, under a halo of 6 (a = 1 um,
    dx = 0.4 um: 2 a / dx + 1), once refused: the same bits as on one rank."""
    case = dry_case(8e-6, 8e-6, 4.4e-6, walls="smooth", volume_fraction=0.2, psd={"type": "monodisperse", "radius": 1e-6})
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
    works (y and z both periodic), and the refusal says so, with the limit and what does work."""
    case = dry_case(8e-6, 4.4e-6, 4.4e-6, walls="none", volume_fraction=0.1, psd={"type": "monodisperse", "radius": 1e-6})
    code, report, err = check(case, tmp_path, ranks=2)
    assert code == 2, err
    message = report["errors"][0]
    assert message.startswith("ranks = 2: the 11 x 11 nodes across y and z cannot be split into 2 subdomains"), message
    assert "keeps the DEM halo of 6 nodes (2 a_max + dx) beyond its thickest subdomain" in message
    assert "the largest workable rank count below it is 1 (at most 121 in all)" in message


def test_check_for_a_rank_count_from_one_process(tmp_path):
    """-check -check_ranks N gives the grid for N ranks without starting them; the paper's P2
    takes at least 512 ranks (x is not split: every y-z grid of one node per part and more than
    the halo beyond the thickest part of z)."""
    path = REPO / "cases" / "paper" / "3.1-psd" / "p2-phi030-g2.yaml"
    def report(*args: str) -> dict:
        proc = subprocess.run([str(SOLVER), str(path), "-check", *args], env={**os.environ, **MPI_ENV}, capture_output=True, text=True, timeout=120)
        return json.loads(proc.stdout.splitlines()[0])

    one = report()
    ny, nz = one["ny_lattice"], one["lattice"]["nz"]
    halo = (2 * 3.9e-6 + 0.4e-6) / 0.4e-6
    assert one["process_grid"] == [1, 1, 1]
    # z is periodic: P parts workable while nz - ceil(nz / P) >= halo; y has walls
    pz_max = max(p for p in range(1, nz + 1) if p == 1 or nz - math.ceil(nz / p) >= halo)
    assert one["max_ranks"] == ny * pz_max >= 512
    many = report("-check_ranks", "512")
    assert many["ok"] and many["process_grid"] == least_surface_grid(ny, nz, 512)
    too_many = report("-check_ranks", str(one["max_ranks"] + 1))
    assert not too_many["ok"] and f"(at most {one['max_ranks']} in all)" in too_many["errors"][0]
    assert "-check_ranks = 0: the ranks to check for must be at least 1" in report("-check_ranks", "0")["errors"]
