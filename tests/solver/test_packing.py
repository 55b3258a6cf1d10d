"""The random initial packing (DESIGN.md 4): the paper's Weibull P2 (a_max/a_min = 3.9) and its
bidisperse equivalent B2 at phi = 0.3 to 0.55 between rough walls: the bulk fraction built, the
largest overlap checked independently (every pair, minimum image) against 1% of the smaller
radius, every sphere inside the channel, and the same configuration on 1 and 2 ranks."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run_case
from dem_cases import dry_case, snapshots

X, W, Z = (
    24e-6,
    40e-6,
    20e-6,
)  # a smaller box than the paper's (64, 100, 38 um); bench/dem.py packs that one
PSDS = {
    "weibull": {
        "type": "weibull",
        "shape": 1.0,
        "scale": 1.3e-6,
        "min_radius": 1.0e-6,
        "max_radius": 3.9e-6,
        "radius_step": 0.1e-6,
    },
    "bidisperse": {
        "type": "bidisperse",
        "small_radius": 1.47e-6,
        "large_radius": 2.88e-6,
        "small_number_fraction": 0.71,
    },
}


def packing_case(psd, phi, seed=1):
    case = dry_case(X, W, Z, walls="rough", volume_fraction=phi, seed=seed, psd=psd)
    case["dem"]["dt"] = 1e-9
    case["run"]["steps"] = 1
    case["output"] = {"series_interval": 1, "snapshot_interval": 1}
    return case


def largest_overlap(x, a, lx=X, lz=Z, ly=None):
    """max over pairs of (a_i + a_j - r_ij) / min(a_i, a_j), periodic in x and z."""
    worst = 0.0
    for i in range(len(a) - 1):
        d = x[i + 1 :] - x[i]
        d[:, 0] -= lx * np.round(d[:, 0] / lx)
        d[:, 2] -= lz * np.round(d[:, 2] / lz)
        if ly:
            d[:, 1] -= ly * np.round(d[:, 1] / ly)
        r = np.sqrt((d * d).sum(axis=1))
        worst = max(worst, float(np.max((a[i] + a[i + 1 :] - r) / np.minimum(a[i], a[i + 1 :]))))
    return worst


@pytest.mark.parametrize("phi", [0.3, 0.4, 0.5, 0.55])
@pytest.mark.parametrize("kind", list(PSDS))
def test_packing(tmp_path, kind, phi):
    run = run_case(packing_case(PSDS[kind], phi), tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    start = run.events()[0]
    snap = snapshots(run.result)
    x, a = snap["position"][0], snap["radius"]
    assert len(a) == start["particles"]
    v = 4 / 3 * np.pi * a**3
    assert abs(v.sum() - phi * X * W * Z) <= 0.5 * v.min() * (
        1 + 1e-9
    )  # the target, to half a smallest particle
    assert largest_overlap(x, a) < 0.01
    assert np.all(x[:, 1] - a >= -1e-12 * W) and np.all(
        x[:, 1] + a <= W * (1 + 1e-12)
    )  # inside the channel
    assert np.all((x[:, 0] >= 0) & (x[:, 0] < X) & (x[:, 2] >= 0) & (x[:, 2] < Z))
    assert start["packing_seconds"] < 60


def test_packing_rank_independent_and_seeded(tmp_path):
    runs = {}
    for ranks, seed in ((1, 1), (2, 1), (1, 2)):
        run = run_case(
            packing_case(PSDS["weibull"], 0.5, seed), tmp_path / f"r{ranks}s{seed}", ranks=ranks
        )
        assert run.returncode == 0, run.stderr
        runs[ranks, seed] = snapshots(run.result)["position"][0]
    assert np.array_equal(runs[1, 1], runs[2, 1])
    assert not np.array_equal(runs[1, 1], runs[1, 2])


def test_packing_that_cannot_converge_is_refused(tmp_path):
    case = packing_case(PSDS["bidisperse"], 0.5)
    case["particles"]["packing_iterations"] = 5
    run = run_case(case, tmp_path)
    assert run.returncode == 2
    assert not run.result.exists()
    assert "particles.volume_fraction = 0.5: the random packing did not converge" in run.stderr
    assert "after 5 iterations" in run.stderr and "above the 0.002 it must reach" in run.stderr


def test_resolved_case_reruns_the_same_scene(tmp_path):
    """The result's `case` attribute (the resolved case) runs again to the same particles."""
    import h5py
    import yaml

    first = run_case(packing_case(PSDS["weibull"], 0.4), tmp_path / "a")
    assert first.returncode == 0, first.stderr
    with h5py.File(first.result, "r") as f:
        resolved = yaml.safe_load(f.attrs["case"])
    again = run_case(resolved, tmp_path / "b")
    assert again.returncode == 0, again.stderr
    a, b = snapshots(first.result), snapshots(again.result)
    assert np.array_equal(a["radius"], b["radius"]) and np.array_equal(a["position"], b["position"])


PAPER_WEIBULL = {
    "P1": (0.6, 1.0e-6),
    "P2": (1.0, 1.3e-6),
    "P3": (1.8, 2.0e-6),
    "P2,1": (1.2, 0.9e-6),
    "P2,2": (1.0, 1.7e-6),
}


@pytest.mark.parametrize("name", list(PAPER_WEIBULL))
def test_packing_paper_domain_phi_055(tmp_path, name):
    """The paper's five Weibull distributions (Table 1 parameters, 1 to 3.9 um in 0.1 um) at
    phi = 0.55 in the paper's domain, 64 x 100 x 38 um, between rough walls."""
    shape, scale = PAPER_WEIBULL[name]
    psd = {**PSDS["weibull"], "shape": shape, "scale": scale}
    case = dry_case(64e-6, 100e-6, 38e-6, walls="rough", volume_fraction=0.55, seed=1, psd=psd)
    case["dem"]["dt"] = 1e-9
    case["run"]["steps"] = 1
    case["output"] = {"series_interval": 1, "snapshot_interval": 1}
    run = run_case(case, tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    start = run.events()[0]
    snap = snapshots(run.result)
    x, a = snap["position"][0], snap["radius"]
    assert largest_overlap(x, a, 64e-6, 38e-6) < 0.01
    v = 4 / 3 * np.pi * a**3
    assert abs(v.sum() - 0.55 * 64e-6 * 100e-6 * 38e-6) <= 0.5 * v.min() * (1 + 1e-9)
    assert np.all(x[:, 1] >= a * (1 - 1e-12)) and np.all(x[:, 1] + a <= 100e-6 * (1 + 1e-12))
    assert a.max() / a.min() == pytest.approx(3.9)
    assert start["packing_seconds"] < 120  # minutes, not hours, on one core


def test_packing_periodic_box(tmp_path):
    """walls: none: y is periodic too, and the packing wraps every centre into the box."""
    case = packing_case(PSDS["bidisperse"], 0.5)
    case["walls"] = {"type": "none"}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    snap = snapshots(run.result)
    x, a = snap["position"][0], snap["radius"]
    assert largest_overlap(x, a, X, Z, W) < 0.01
    assert np.all((x >= 0) & (x < np.array([X, W, Z])))
    assert np.any(x[:, 1] - a < 0)  # spheres straddle the periodic y edge: no walls
