"""`make verify LADDER=reduced` (cases/verification/verify.py, issue 9): every verification case
on its short ladder, each rung's error against its analytic or published reference, and the order
at which the error falls. About 7 minutes on one idle core, 4 on two (two rungs at once)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from conftest import REPO

sys.path.insert(0, str(REPO / "cases" / "verification"))
import verify  # noqa: E402


@pytest.fixture(scope="module")
def study(tmp_path_factory, solver):
    assert solver.exists()
    out = tmp_path_factory.mktemp("verify")
    summaries = verify.run_ladder("reduced", out, jobs=2)  # both cores: the errors are the same
    return {s["name"]: s for s in summaries}, out


def errors(summary) -> dict[float, float]:
    return {r["resolution"]: r["error"] for r in summary["rungs"]}


def test_report_written(study):
    cases, out = study
    assert set(cases) == {c.name for c in verify.CASES}
    for name in ("report.md", "results.json", "results.csv", "error_vs_time.png"):
        assert (out / name).stat().st_size > 0
    for s in cases.values():
        assert all(r["wall_time"] > 0 for r in s["rungs"])  # the solver's /timing total


def test_poiseuille_second_order(study):
    """The parabola G y (W - y) / (2 rho nu) with halfway bounce-back walls: second order."""
    s = study[0]["poiseuille"]
    assert s["order"] >= 1.9, s
    assert abs(errors(s)[16]) <= 0.01


def test_shear_wave_decay_rate_error_falls(study):
    """The decay rate against nu k^2: at least second order, below 0.01% at 64 nodes."""
    s = study[0]["shear_wave"]
    e = np.abs(list(errors(s).values()))
    assert np.all(np.diff(e) < 0), e
    assert min(s["pairwise_orders"]) >= 2.0, s
    assert e[-1] < 1e-4


def test_collision_against_hertz(study):
    """Velocity Verlet on the Hertz law: the contact time closes on Hertz's at second order,
    within 0.1% at 40 steps per contact; an undamped impact gives back its energy to 0.01%."""
    s = study[0]["collision"]
    e = errors(s)
    assert abs(e[40]) < 1e-3 and abs(e[80]) < 2e-4, e
    assert s["pairwise_orders"][-1] >= 1.8, s
    for r in s["rungs"]:
        if r["resolution"] >= 40:
            assert abs(r["extra"]["restitution_error"]) < 1e-4, r


def test_drag_of_a_sphere_array_against_sangani_acrivos(study):
    """K of the simple cubic array at phi = 0.122 below the published value, by 18.4% at
    a/dx = 4 and within 6% at 8 (solver/PSM.md), falling at better than 1.5."""
    s = study[0]["drag_array"]
    e = errors(s)
    assert e[4] < e[8] < 0, e
    assert abs(e[8]) < 0.06, e
    assert s["order"] > 1.5, s
    for r in s["rungs"]:
        assert r["extra"]["steady"] < 1e-6, r


def test_clear_fluid_box_accelerates_at_g_over_rho_to_round_off(study):
    for r in study[0]["suspension"]["rungs"]:
        assert r["extra"]["clear_fluid_error"] < 1e-12, r


def test_suspension_accelerates_at_g_over_rho(study):
    """DESIGN.md 4: a neutrally buoyant suspension under G accelerates at G / rho, fluid and
    particle alike (the internal mass, solver/PSM.md; without it -6.13% at phi = 0.065)."""
    for r in study[0]["suspension"]["rungs"]:
        assert abs(r["error"]) < 1e-3, r
        assert abs(r["extra"]["particle_error"]) < 1e-3, r


def test_settling_sphere_between_walls_against_faxen(study):
    """Issue 8: the sphere at a quarter of the gap (a / l = 1/2) settles faster than Faxen's
    velocity, by less than 10% at a/dx = 5, and the error falls with resolution."""
    s = study[0]["settling"]
    e = errors(s)
    assert 0 < e[5] < e[4], e
    assert e[5] < 0.10, e
    for r in s["rungs"]:
        assert r["extra"]["unsteady"] < 1e-3, r


def test_settling_sphere_converges_at_second_order(study):
    """Second order against the rungs' own limit (the paper's figure 3 claims it against Faxen,
    which this does not reproduce). Against Faxen the order is 1.5, because the ladder
    converges to +1.5 to 2% rather than to Faxen (docs/verification/README.md): about 0.9% of
    that is the periodic cell of X = Z = 12 a, and Faxen's series at a / l = 1/2 is itself
    uncertain by its next term, of order (a/l)^6 = 1.6%. Against their own limit the rungs
    a/dx = 4, 5, 6 close at order 2.17, to +1.98% (the full ladder: 1.98, to +1.46%)."""
    sc = study[0]["settling"]["self_convergence"]
    assert 1.7 < sc["order"] < 2.7, sc
    assert 0 < sc["limit"] < 0.03, sc  # the cell's +0.9% and Faxen's truncation


def test_calibrated_radius_drag_within_two_percent(study):
    """particles.hydrodynamic_radius: calibrated (a + 1.07 dx^2 / a, fitted at a/dx = 12 and 16):
    the array drag within 2% of Sangani & Acrivos at a/dx = 4 and 8 (+1.93%, +0.05%)."""
    e = errors(study[0]["drag_array_calibrated"])
    assert abs(e[4]) < 0.02 and abs(e[8]) < 0.005, e


def test_calibrated_radius_settling_within_two_percent_of_faxen(study):
    """The same calibration on a reference it took no part in: the sphere settling between walls
    within 2% of Faxen at a/dx = 4 and 5 (-0.91%, +0.18%; the paper's method: +9.95%, +6.89%)."""
    e = errors(study[0]["settling_calibrated"])
    assert abs(e[4]) < 0.02 and abs(e[5]) < 0.02, e
    for r in study[0]["settling_calibrated"]["rungs"]:
        assert r["extra"]["unsteady"] < 1e-3, r
