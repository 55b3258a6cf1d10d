"""Conservation in a dense periodic box of frictionless, perfectly elastic spheres (e = 1, mu = 0):
total energy (kinetic + rotational + Hertz elastic) drifts by less than 1e-4 over 1e5 steps, and
momentum is conserved to round-off (each pair force is evaluated once, in one frame, and applied
with opposite signs)."""

from __future__ import annotations

import numpy as np

from conftest import run_case
from dem_cases import dry_case, mass, series

A = 1.0e-6
SPACING = 2.2e-6
N_SIDE = 4
STEPS = 100_000


def test_energy_and_momentum_dense_box(tmp_path):
    rng = np.random.default_rng(7)
    box = N_SIDE * SPACING  # phi = 64 (4/3 pi a^3) / box^3 = 0.39
    grid = (np.arange(N_SIDE) + 0.5) * SPACING
    centres = np.array([(x, y, z) for x in grid for y in grid for z in grid])
    centres += rng.uniform(-0.05e-6, 0.05e-6, centres.shape)
    velocities = rng.normal(0.0, 0.05, centres.shape)
    positions = np.hstack([centres, np.full((len(centres), 1), A)])
    case = dry_case(
        box,
        box,
        box,
        walls="none",
        positions=positions.ravel().tolist(),
        velocities=velocities.ravel().tolist(),
        contact={"restitution": 1.0, "friction": 0.0},
    )
    case["dem"]["dt"] = 2.0e-9
    case["run"]["steps"] = STEPS
    case["output"] = {"series_interval": 1000}
    run = run_case(case, tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    s = series(run.result)
    assert s["step"][-1] == STEPS
    assert (
        s["contacts"].max() > 0 and np.count_nonzero(s["contacts"]) > len(s["contacts"]) // 2
    )  # a dense, colliding box
    energy = s["total_energy"]
    e0 = 0.5 * mass(A) * np.sum(velocities**2)
    assert abs(energy[0] - e0) <= 1e-12 * e0  # the initial row is the input
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-4, drift
    assert np.all(s["rotational_energy"] == 0)  # frictionless: no torque
    p0 = mass(A) * velocities.sum(axis=0)
    scale = mass(A) * np.abs(velocities).sum()
    for k, axis in enumerate("xyz"):
        p = s[f"momentum_{axis}"]
        assert abs(p[0] - p0[k]) <= 1e-12 * scale
        assert np.max(np.abs(p - p[0])) <= 1e-12 * scale, axis
