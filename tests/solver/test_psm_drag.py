"""The drag on a fixed sphere in a periodic simple cubic array (one sphere in a periodic box)
against the published series of Hasimoto (1959) as extended by Sangani & Acrivos (1982), which
Zick & Homsy (1982) confirm: K = F / (6 pi mu a U), U the superficial velocity, F = G V the
force per sphere that balances the pressure gradient in steady flow.

Measured with the paper's method (NT weighting (2.8), NEBB operator (2.10), tau = 1): the PSM
underestimates the drag, by 18% at a/dx = 4, 9% at 6, 5.5% at 8, 2.4% at 12 and 1.4% at 16
(phi = 0.12), an error that falls at second order; see solver/PSM.md for the table. The issue
asked for 2% at a/dx = 8: the paper's method does not reach it. particles.hydrodynamic_radius:
calibrated covers the cells of a + 1.07 dx^2 / a instead, the constant fitted at phi = 0.12 from
a/dx = 12 and 16; it is checked here at a/dx = 4 and 8 and at a/dx = 6, phi = 0.065, which took
no part in the fit (+1.93%, +0.05%, +0.81%)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import read_result, run_case
from suspension_cases import DX, NU, RHO, sangani_acrivos_sc, suspension_case

G = 1.0e4  # Pa/m: Re far below 1


def drag(tmp_path, a_dx: float, n: int, steps: int, radius: str = "contact") -> dict:
    a, L = a_dx * DX, n * DX
    case = suspension_case(
        n,
        n,
        n,
        [L / 2, L / 2, L / 2, a],
        gradient=G,
        steps=steps,
        series=100,
        fixed=True,
        hydrodynamic_radius=radius,
    )
    run = run_case(case, tmp_path / f"a{a_dx:g}-n{n}-{radius}", timeout=300)
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    U = s["mean_velocity"]
    phi = 4.0 / 3.0 * math.pi * a**3 / L**3
    K = G * L**3 / (6.0 * math.pi * RHO * NU * a * U[-1])
    return {
        "phi": phi,
        "K": K,
        "error": K / sangani_acrivos_sc(phi) - 1.0,
        "steady": abs(U[-1] - U[-2]) / U[-1],
        "force_balance": s["hydrodynamic_force_x"][-1] / (G * L**3),
    }


@pytest.fixture(scope="module")
def ladder(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("drag")
    return {
        a: drag(tmp, a, n, steps) for a, n, steps in ((4, 13, 2500), (6, 20, 3500), (8, 26, 4500))
    }


def test_steady_state_and_force_balance(ladder):
    for a, r in ladder.items():
        assert r["steady"] < 1e-6, (a, r)
        assert r["force_balance"] == pytest.approx(1.0, abs=1e-6), (a, r)  # the sphere takes G V


def test_drag_converges_at_second_order(ladder):
    e = {a: ladder[a]["error"] for a in ladder}
    assert e[4] < e[6] < e[8] < 0, e  # below the reference and closing in
    order = math.log(e[6] / e[8]) / math.log(8 / 6)
    assert order > 1.5, (order, e)
    assert abs(e[8]) < 0.06, e


def test_drag_at_a_second_volume_fraction(tmp_path, ladder):
    r = drag(tmp_path, 6, 24, 6000)  # phi = 0.065
    assert r["phi"] == pytest.approx(0.0654, abs=1e-4)
    assert r["steady"] < 1e-6 and r["force_balance"] == pytest.approx(1.0, abs=1e-6)
    assert -0.08 < r["error"] < 0, r
    assert np.isfinite(r["K"])


@pytest.mark.parametrize(("a_dx", "n", "steps"), [(4, 13, 2500), (8, 26, 4500), (6, 24, 6000)])
def test_calibrated_hydrodynamic_radius_within_two_percent(tmp_path, a_dx, n, steps):
    r = drag(tmp_path, a_dx, n, steps, radius="calibrated")
    assert r["steady"] < 1e-6 and r["force_balance"] == pytest.approx(1.0, abs=1e-6)
    assert abs(r["error"]) < 0.02, r


def test_a_settling_sphere_meets_the_drag_of_the_fixed_one(tmp_path, ladder):
    """A free sphere twice as dense as the fluid settling under gravity in the periodic box, the
    box's net force balanced by a pressure gradient on everything (-m g / V): in the sphere's
    frame the same flow as the fixed array (Galilean invariance), so the same K, with the
    velocity relative to the suspension, v_p - <u>. This checks the moving solid's boundary
    velocity, its share of the force and its DEM integration against the fixed case."""
    a_dx, n, steps = 8, 26, 4500
    a, L = a_dx * DX, n * DX
    V, mp, Gc = L**3, 2000.0 * 4.0 / 3.0 * math.pi * a**3, 1.0e4
    g = Gc * V / mp
    case = suspension_case(
        n,
        n,
        n,
        [L / 2, L / 2, L / 2, a],
        gradient=-Gc,
        steps=steps,
        series=100,
        gravity=[g, 0.0, 0.0],
    )
    case["particles"]["density"] = 2000.0
    run = run_case(case, tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    U = s["momentum_x"] / mp - s["mean_velocity"]
    assert abs(U[-1] - U[-2]) / U[-1] < 1e-6  # terminal
    assert s["hydrodynamic_force_x"][-1] == pytest.approx(
        -mp * g, rel=1e-6
    )  # the fluid holds the weight
    assert np.all(s["momentum_error"] < 1e-10)
    K = Gc * V / (6.0 * math.pi * RHO * NU * a * U[-1])
    assert K == pytest.approx(ladder[8]["K"], rel=1e-3)
