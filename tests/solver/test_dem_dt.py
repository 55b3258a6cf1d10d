"""The DEM time-step criterion (2.7) with Hertz stiffness at the largest overlap the case can reach,
dem.substeps: auto, and the refusal (with the substeps that would work) without it."""

from __future__ import annotations

import math

import pytest

from conftest import run_case
from dem_cases import check, dry_case, estar, mass, snapshots

A = 1.0e-6
REFUSED = 2


def dt_max_reference(rstar, m, overlap, e):
    """(2.7): dt_max = 2/w (sqrt(1 + z^2) - z), w = sqrt(k_n/m), z = gamma_n / (2 m w), Hertz at
    the overlap."""
    beta = math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)
    kn = 4 / 3 * estar() * math.sqrt(rstar * overlap)
    gn = -2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * estar() * math.sqrt(rstar * overlap) * m)
    w = math.sqrt(kn / m)
    z = gn / (2 * m * w)
    return 2 / w * (math.sqrt(1 + z * z) - z)


def mono(walls="smooth", dt=1e-9, **extra):
    case = dry_case(
        16e-6,
        16e-6,
        16e-6,
        walls=walls,
        volume_fraction=0.2,
        psd={"type": "monodisperse", "radius": A},
    )
    case["dem"]["dt"] = dt
    case["dem"].update(extra)
    return case


def test_criterion_smooth_walls(tmp_path):
    # the stiffest contact of the smallest sphere: a plane, R* = a, m* = m, at
    # stability.max_overlap = 0.1 of a
    code, report, err = check(mono("smooth"), tmp_path)
    assert code == 0, err
    want = dt_max_reference(A, mass(A), 0.1 * A, 0.8)
    assert report["dem_dt_max"] == pytest.approx(want, rel=1e-12)
    assert report["dem_dt_ratio"] == pytest.approx(1e-9 / want, rel=1e-12)
    assert report["dem_substeps"] == 1


def test_criterion_paper_setting(tmp_path):
    """The paper: dt_DEM = dt = 2.667e-8 s gives dt_DEM/dt_max about 0.2 (section 2.3); with its
    E = 1e7 Pa that is 1 um spheres at 1% overlap (DESIGN.md 4a)."""
    case = mono("none", dt=2.667e-8)
    case["stability"] = {"max_overlap": 0.01}
    code, report, err = check(case, tmp_path)
    assert code == 0, err
    assert report["dem_dt_max"] == pytest.approx(
        dt_max_reference(A / 2, mass(A), 0.01 * A, 0.8), rel=1e-12
    )
    assert 0.13 < report["dem_dt_ratio"] < 0.25


def test_substeps_auto(tmp_path):
    dt = 1e-7
    code, report, err = check(mono("smooth", dt=dt, substeps="auto"), tmp_path)
    assert code == 0, err
    ratio = dt / dt_max_reference(A, mass(A), 0.1 * A, 0.8)
    assert report["dem_substeps"] == math.ceil(ratio / 0.5)
    assert report["dem_dt_ratio"] == pytest.approx(ratio / report["dem_substeps"], rel=1e-12)
    assert report["dem_dt_ratio"] <= 0.5


def test_too_large_dt_refused_with_the_substeps_that_work(tmp_path):
    dt = 1e-7
    ratio = dt / dt_max_reference(A, mass(A), 0.1 * A, 0.8)
    need = math.ceil(ratio / 0.5)
    run = run_case(mono("smooth", dt=dt), tmp_path)
    assert run.returncode == REFUSED
    assert not run.result.exists()
    msg = run.stderr
    assert (
        "dem.dt = 1e-07" in msg
        and f"dt_DEM/dt_max = {ratio:.4g}" in msg
        and "stability.max_dem_dt_ratio = 0.5" in msg
    )
    assert f"dem.substeps: {need} (or auto)" in msg


def test_substeps_give_the_same_collision(tmp_path):
    """A head-on collision at dem.dt = 2e-8 s with auto substeps: the restitution and the rebound
    speed come out as with a fine step."""
    v = 0.05
    case = dry_case(
        12e-6,
        12e-6,
        12e-6,
        walls="none",
        positions=[4e-6, 6e-6, 6e-6, A, 6.002e-6, 6e-6, 6e-6, A],
        velocities=[v, 0, 0, -v, 0, 0],
        contact={"restitution": 0.8},
    )
    case["dem"] = {"dt": 2e-8, "substeps": "auto"}
    case["stability"] = {"max_dem_dt_ratio": 0.05}
    case["run"]["steps"] = 30
    case["output"] = {"series_interval": 1, "snapshot_interval": 30}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.events()[0]["substeps"] > 1
    vel = snapshots(run.result)["velocity"][-1]
    assert (vel[1, 0] - vel[0, 0]) / (2 * v) == pytest.approx(0.8, rel=0.01)
