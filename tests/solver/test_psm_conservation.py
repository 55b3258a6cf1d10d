"""The coupling conserves momentum (DESIGN.md 4; issue: fluid plus particles to 1e-10, every step):
what the fluid loses at the covered nodes the particles gain, F = -sum c_i B Omega^s_i summed
exactly, with the walls' impulse, the rough walls' spheres and the body force accounted. The
series column momentum_error is that balance, relative; every row must hold it."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import read_result, run_case
from suspension_cases import DX, RHO, sphere_volume, suspension_case

# Four particles in a periodic box, the first two pressed together at the start: they cross the
# subdomain boundaries of 2 and 4 ranks, push each other apart and drag the fluid along.
MOVING = [
    3.2e-6, 4.0e-6, 4.4e-6, 1.2e-6,
    3.2e-6, 6.28e-6, 4.4e-6, 1.1e-6,
    6.4e-6, 5.6e-6, 8.8e-6, 1.0e-6,
    1.6e-6, 9.6e-6, 8.0e-6, 1.3e-6,
]  # fmt: skip
VELOCITIES = [0.0, 1.5, 0.0, 0.0, -1.5, 0.5, -0.8, 0.4, -1.2, 0.6, -0.9, 0.7]  # m/s


@pytest.mark.parametrize("substeps", [1, 3])
def test_momentum_in_a_periodic_box_without_force(tmp_path, substeps):
    """With DEM substeps the fluid's force is held over the step's substeps."""
    case = suspension_case(20, 32, 32, MOVING, velocities=VELOCITIES, steps=400)
    case["dem"] = {"substeps": substeps}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    assert np.all(s["momentum_error"] < 1e-10), s["momentum_error"].max()
    assert np.all(s["mass_error"] < 1e-14)
    # the fluid took a good share of the particles' momentum, and they met
    p = np.stack([s["momentum_x"], s["momentum_y"], s["momentum_z"]], axis=1)
    assert np.linalg.norm(p[-1]) < 0.5 * np.linalg.norm(p[0])
    assert s["contacts"].max() >= 1


@pytest.mark.parametrize("walls", ["smooth", "rough"])
def test_momentum_in_a_walled_channel_under_a_pressure_gradient(tmp_path, walls):
    # one particle pressed 0.02 um into the lower wall (into the plane, or into the wall sphere
    # below it: rough walls of a_w = a_min = 1.2 um, W + 2 a_w = 38 dx), one moving to the upper
    positions = [
        4.0e-6 / 3,
        1.18e-6,
        4.0e-6 / 3,
        1.2e-6,
        5.0e-6,
        11.5e-6,
        4.0e-6,
        1.2e-6,
        3.0e-6,
        6.4e-6,
        6.0e-6,
        1.6e-6,
    ]
    case = suspension_case(
        20,
        32,
        20,
        positions,
        walls=walls,
        gradient=2.0e6,
        steps=400,
        velocities=[0, 0, 0, 0, 0.5, 0, 0, 0, 0],
    )
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    r = read_result(run.result)
    s = r.series
    assert np.all(s["momentum_error"] < 1e-10), s["momentum_error"].max()
    assert np.all(s["mass_error"] < 1e-14)
    assert s["contacts"].max() >= 1  # the walls pushed back
    assert s["mean_velocity"][-1] > 0 and s["hydrodynamic_force_x"][-1] > 0


def test_suspension_accelerates_as_one_body(tmp_path):
    """A neutrally buoyant suspension in a periodic box under G accelerates as one body at G / rho
    (DESIGN.md 4), fluid and particles alike. The PSM keeps fluid inside each particle; without
    the internal mass (CouplingForces) it would count in the mass G moves and the common
    acceleration would be G V / (rho V + rho_p V_p), 4.5% less here (solver/PSM.md)."""
    G = 1.0e5
    positions = [
        2.0e-6,
        2.0e-6,
        2.0e-6,
        1.6e-6,
        6.0e-6,
        6.0e-6,
        6.4e-6,
        1.6e-6,
        2.0e-6,
        6.4e-6,
        5.6e-6,
        1.2e-6,
    ]
    case = suspension_case(24, 24, 24, positions, gradient=G, steps=1200, series=50)
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    V = (24 * DX) ** 3
    Vp = sum(sphere_volume(positions[4 * k + 3]) for k in range(3))
    m = RHO * np.array([sphere_volume(positions[4 * k + 3]) for k in range(3)])
    a_common = G / RHO
    assert Vp / V > 0.04  # G V / (rho V + rho_p V_p) is 1 / (1 + Vp / V) of it
    t = s["time"]
    late = t > 0.5 * t[-1]
    a_fluid = np.polyfit(t[late], s["mean_velocity"][late], 1)[0]
    a_particles = np.polyfit(t[late], s["momentum_x"][late] / m.sum(), 1)[0]
    assert a_fluid == pytest.approx(a_common, rel=1e-4)  # measured 4e-8 and 2e-6
    assert a_particles == pytest.approx(a_common, rel=1e-4)
    # the particles took the body force on the fluid they cover, G V_p, through the coupling
    assert s["hydrodynamic_force_x"][-1] == pytest.approx(m.sum() * a_common, rel=1e-4)
    assert np.all(s["momentum_error"] < 1e-10)
