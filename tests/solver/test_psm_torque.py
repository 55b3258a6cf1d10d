"""The hydrodynamic torque (particles.hydrodynamic_torque): a free sphere spins at half the
vorticity of the flow it sits in (Faxen's law for the torque, exact in Stokes flow), and the
internal inertia keeps a dense suspension with an enlarged hydrodynamic radius stable
(solver/PSM.md, "The internal inertia")."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from test_process_grid import dense_suspension

from conftest import run_case

DX = 0.5e-6
NY, NXZ, A = 48, 24, 4  # nodes across, along and through the channel; sphere radius in dx
MU, RHO, G = 1.0e-3, 1000.0, 2.0e5
W = NY * DX


def spinning_sphere(radius: str, steps: int) -> dict:
    """One neutrally buoyant sphere (a/dx = 4) a third of the way across a channel (W/a = 12:
    its gap to the wall is 3 a), in the Poiseuille flow that starts from rest around it."""
    return {
        "name": "spin",
        "domain": {"length": NXZ * DX, "width": W, "depth": NXZ * DX},
        "lattice": {"dx": DX, "tau": 1.0},
        "fluid": {"density": RHO, "viscosity": MU / RHO, "pressure_gradient": G},
        "walls": {"type": "smooth"},
        "particles": {
            "density": RHO,
            "positions": [NXZ * DX / 2, W / 3, NXZ * DX / 2, A * DX],
            "hydrodynamic_torque": True,
            "hydrodynamic_radius": radius,
            "contact": {"young_modulus": 1.0e7, "restitution": 0.8, "friction": 0.5},
        },
        "run": {"steps": steps},
        "output": {"series_interval": 100, "profile_interval": 1000, "snapshot_interval": 250},
    }


def clear_shear(t: float, y: float, terms: int = 400) -> float:
    """du/dy of plane Poiseuille flow started from rest (the series solution): the flow the sphere
    sits in, without the sphere."""
    k = 2 * np.arange(terms) + 1
    nu = MU / RHO
    steady = G / (2 * MU) * (W - 2 * y)
    transient = np.sum(
        4
        * G
        * W**2
        / (MU * np.pi**3 * k**3)
        * (k * np.pi / W)
        * np.cos(k * np.pi * y / W)
        * np.exp(-((k * np.pi / W) ** 2) * nu * t)
    )
    return float(steady - transient)


@pytest.mark.parametrize("radius", ["contact", "fitted"])
def test_a_free_sphere_spins_at_half_the_vorticity(tmp_path, radius):
    """Faxen: a torque-free sphere turns at half the vorticity at its centre, -1/2 du/dy here.
    Measured 0.982-0.990 of it at steps 1000-2000 (the flow still developing; the sphere slows
    the mean flow by 0.3%, the wall 3 a away turns it slower by a few 0.1% (Goldman, Cox &
    Brenner 1967)); 3% leaves room for those. The spin of a free sphere is where its torque
    vanishes, so this checks the torque's arm and sign (T = sum r x dp over its nodes, with the
    solid velocity v + w x r), not its size. The other components stay zero (the flow has no
    other vorticity)."""
    run = run_case(spinning_sphere(radius, 2000), tmp_path)
    assert run.returncode == 0, run.stderr
    with h5py.File(run.result) as f:
        steps = f["snapshots/step"][...]
        dt = f["series/time"][1] / f["series/step"][1]
        w = f["snapshots/particles/angular_velocity"][:, 0, :]
        y = f["snapshots/particles/position"][:, 0, 1]
    later = steps >= 1000
    ratio = np.array(
        [w[i, 2] / (-0.5 * clear_shear(steps[i] * dt, y[i])) for i in np.flatnonzero(later)]
    )
    assert np.all(np.abs(ratio - 1) < 0.03), ratio
    assert np.all(np.abs(w[later, :2]) < 1e-9 * np.abs(w[later, 2:])), w[later]


@pytest.mark.parametrize("radius", ["fitted", "calibrated", 1.0])
def test_an_enlarged_radius_with_the_torque_stays_stable(tmp_path, radius):
    """The dense bidisperse suspension between rough walls of test_process_grid (phi 0.3, a/dx 2.5
    and 4, G = 2e7 Pa/m): without the internal inertia, any enlarged radius made the fluid's
    spin grow 1.3-fold a step next to the wall, Mach above 1 at step 51 (solver 0.7.0). Now it runs
    on, with the momentum balance and the mass at round-off, like the contact radius."""
    case = dense_suspension()
    case["particles"]["hydrodynamic_radius"] = radius
    case["run"] = {"steps": 400}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stdout[-2000:]
    with h5py.File(run.result) as f:
        s = f["series"]
        assert s["step"][-1] == 400
        assert np.max(np.abs(s["momentum_error"][...])) < 1e-12
        assert np.max(np.abs(s["mass_error"][...])) < 1e-12
        assert np.max(s["max_mach"][...]) < 0.05  # the flow's own: 0.010 at every radius
