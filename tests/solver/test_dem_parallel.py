"""Rank independence (DESIGN.md principle 3): a dense, frictional, bidisperse packing falling under
gravity across y and z subdomains writes bitwise the same particle series and snapshots on 1, 2,
3 and 4 ranks; particles cross subdomain boundaries (migration with contact history) many times."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run_case
from dem_cases import falling_case as shared_falling_case
from dem_cases import series, snapshots

STEPS = 3000


def falling_case():
    return shared_falling_case(STEPS, {"series_interval": 50, "snapshot_interval": 500})


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for ranks in (1, 2, 3, 4):
        run = run_case(
            falling_case(), tmp_path_factory.mktemp(f"r{ranks}"), ranks=ranks, timeout=300
        )
        assert run.returncode == 0, run.stderr
        out[ranks] = (series(run.result), snapshots(run.result))
    return out


@pytest.mark.parametrize("ranks", [2, 3, 4])
def test_series_and_snapshots_bitwise_identical(runs, ranks):
    s1, p1 = runs[1]
    s, p = runs[ranks]
    for key in s1:
        if key == "wall_time":
            continue
        assert np.array_equal(s1[key], s[key]), key
    for key in ("id", "radius", "species", "position", "velocity", "angular_velocity"):
        assert np.array_equal(p1[key], p[key]), key


def test_particles_crossed_subdomains_and_touched(runs):
    s, p = runs[1]
    x = p["position"]
    assert s["contacts"].max() >= 10 and s["max_overlap"].max() > 0
    assert np.abs(p["angular_velocity"][-1]).max() > 0  # friction acted
    # with 2 x 2 ranks the y and z subdomain edges are mid-box: count crossings of both midplanes
    width, depth = 12e-6, 12e-6
    cross_y = np.count_nonzero(np.diff(np.sign(x[:, :, 1] - width / 2), axis=0))
    moved_z = np.abs(np.diff(x[:, :, 2], axis=0))
    wrapped = np.count_nonzero(moved_z > depth / 2)  # crossings of the periodic z edge
    cross_z = np.count_nonzero(np.diff(np.sign(x[:, :, 2] - depth / 2), axis=0))
    assert cross_y >= 10 and cross_z >= 10 and wrapped > 0, (
        cross_y,
        cross_z,
        wrapped,
    )  # seen at the snapshots only


def test_ghosts_and_reverse_sums_check_out(runs, tmp_path):
    """dem.check_exchange: every step a reverse sum of (1, x) over the ghosts must give each owner
    its number of copies g and g x, and the copies must add up to the ghosts stored (else exit 1);
    the check leaves the results bitwise as they were."""
    case = falling_case()
    case["dem"]["check_exchange"] = True
    run = run_case(case, tmp_path, ranks=4, timeout=300)
    assert run.returncode == 0, run.stderr
    s1, _ = runs[1]
    s = series(run.result)
    for key in s1:
        if key != "wall_time":
            assert np.array_equal(s1[key], s[key]), key
