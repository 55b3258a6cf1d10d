"""Dispersion C_j (3.1), C (3.2), segregation C_Sigma (3.3) and the solid fraction profile,
checked against an independent computation from the particle snapshot and against limits."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from conftest import run_case
from dem_cases import DX, dry_case

X, W, Z = 24 * DX, 100 * DX, 24 * DX  # 9.6 um x 40 um x 9.6 um
SMALL, LARGE = 1.0e-6, 1.6e-6


def scene(positions, walls="smooth", bins=20, steps=2):
    flat = [v for p in positions for v in p]
    case = dry_case(X, W, Z, walls=walls, positions=flat)
    case["run"] = {"steps": steps}
    case["output"] = {
        "series_interval": 1,
        "profile_interval": 1,
        "profile_bins": bins,
        "snapshot_interval": 1,
    }
    return case


def run(tmp_path, case, ranks=1):
    result = run_case(case, tmp_path / f"r{ranks}", ranks=ranks, mpirun=ranks > 1)
    assert result.returncode == 0, result.stderr
    with h5py.File(result.result, "r") as f:
        series = {k: f["series"][k][...] for k in f["series"]}
        profiles = {k: f["profiles"][k][...] for k in f["profiles"]}
        snap = {k: f["snapshots/particles"][k][...] for k in f["snapshots/particles"]}
        snap["step"] = f["snapshots/step"][...]
        phi_bulk = f["species/bulk_volume_fraction"][...]
    return series, profiles, snap, phi_bulk


def layered(rng, radii, y_of, n_per_layer=9):
    """Non-overlapping spheres on a square layout in x-z, one layer per y from y_of."""
    out = []
    spacing = X / 3
    for a, y in zip(radii, y_of, strict=True):
        for k in range(n_per_layer):
            x = (k % 3 + 0.5) * spacing + rng.uniform(-0.1, 0.1) * DX
            z = (k // 3 + 0.5) * spacing + rng.uniform(-0.1, 0.1) * DX
            out.append((x, y, z, a))
    return out


def reference(snap, phi_bulk, row):
    """C_j, C, C_Sigma from positions, written out from (3.1)-(3.3)."""
    y = snap["position"][row, :, 1]
    species = snap["species"]
    K = len(phi_bulk)
    cj = np.array([np.mean(np.abs(y[species == j] / W - 0.5)) for j in range(K)])
    c = float(np.sum(cj * phi_bulk) / np.sum(phi_bulk))
    cs = 4 / K * sum(sum(abs(cj[i] - cj[j]) for j in range(K)) / K for i in range(K))
    return cj, c, cs


def test_matches_an_independent_computation_from_the_snapshot(tmp_path):
    rng = np.random.default_rng(7)
    ys = [3e-6, 9e-6, 15e-6, 21e-6, 27e-6, 33e-6, 37e-6]
    radii = [SMALL, LARGE, SMALL, LARGE, LARGE, SMALL, SMALL]
    case = scene(layered(rng, radii, ys))
    series, _, snap, phi_bulk = run(tmp_path, case)
    assert len(phi_bulk) == 2
    for row, step in enumerate(snap["step"]):
        k = int(np.nonzero(series["step"] == step)[0][0])
        cj, c, cs = reference(snap, phi_bulk, row)
        assert np.allclose(series["C_j"][k], cj, rtol=0, atol=1e-12)
        assert series["C"][k] == pytest.approx(c, abs=1e-12)
        assert series["C_sigma"][k] == pytest.approx(cs, abs=1e-12)


def test_all_on_the_mid_plane_gives_zero(tmp_path):
    rng = np.random.default_rng(1)
    case = scene(layered(rng, [SMALL], [W / 2]))
    series, *_ = run(tmp_path, case)
    assert np.all(series["C"] == 0) and np.all(series["C_j"] == 0)
    assert "C_sigma" not in series  # one species: no segregation series


def test_evenly_spread_gives_one_quarter(tmp_path):
    """Layers at (k + 1/2) W / n: the mean distance from the mid-plane is W / 4 exactly."""
    rng = np.random.default_rng(2)
    n = 10
    case = scene(layered(rng, [SMALL] * n, [(k + 0.5) * W / n for k in range(n)]))
    series, *_ = run(tmp_path, case)
    assert series["C"][0] == pytest.approx(0.25, abs=1e-12)


def test_half_the_species_at_the_centre_half_at_the_walls(tmp_path):
    """Small spheres on the mid-plane, large ones touching the walls: C_Sigma = 2 |C_L - C_S|
    = 1 - 2 a_L / W, the paper's maximum of 1 less the radius the walls keep them from."""
    rng = np.random.default_rng(3)
    case = scene(layered(rng, [LARGE, SMALL, LARGE], [LARGE * 1.001, W / 2, W - LARGE * 1.001]))
    series, *_ = run(tmp_path, case)
    expected = 1 - 2 * LARGE * 1.001 / W
    assert series["C_sigma"][0] == pytest.approx(expected, abs=1e-12)
    assert expected > 0.9


def test_phi_profile_integrates_to_the_bulk_fraction(tmp_path):
    rng = np.random.default_rng(4)
    ys = [2e-6, 6.5e-6, 12e-6, 20e-6, 20e-6 + 3.3e-6, 30.1e-6, 37.9e-6]
    radii = [SMALL, LARGE, SMALL, LARGE, SMALL, LARGE, SMALL]
    case = scene(layered(rng, radii, ys), bins=25)
    _, profiles, snap, phi_bulk = run(tmp_path, case)
    volume = sum(4 / 3 * math.pi * a**3 for a in snap["radius"])
    assert sum(phi_bulk) == pytest.approx(volume / (X * W * Z), rel=1e-12)
    for phi, phi_j in zip(profiles["phi"], profiles["phi_j"], strict=True):
        assert np.mean(phi) == pytest.approx(
            volume / (X * W * Z), rel=1e-10
        )  # equal bins: mean = integral / W
        assert np.allclose(phi_j.sum(axis=0), phi, rtol=1e-14, atol=0)
        assert np.mean(phi_j, axis=1) == pytest.approx(phi_bulk, rel=1e-10)
    assert profiles["phi"].shape == (len(profiles["step"]), 25)


def test_rank_independent(tmp_path):
    rng = np.random.default_rng(5)
    ys = [3e-6, 9e-6, 15e-6, 21e-6, 27e-6, 33e-6, 37e-6]
    case = scene(layered(rng, [SMALL, LARGE] * 3 + [SMALL], ys))
    one = run(tmp_path, case, ranks=1)
    for ranks in (2, 3):
        other = run(tmp_path, case, ranks=ranks)
        for name in ("C_j", "C", "C_sigma"):
            assert np.array_equal(one[0][name], other[0][name]), (name, ranks)
        for name in ("phi", "phi_j"):
            assert np.array_equal(one[1][name], other[1][name]), (name, ranks)
