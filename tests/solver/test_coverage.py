"""Solid coverage of lattice cells by spheres (coupling/coverage.c; issue: accurate at a/dx = 2.5):
the summed coverage of a sphere times dx^3 against its exact volume 4/3 pi a^3, over 200 random
positions of its centre against the lattice, and cells wholly inside or outside exactly 1 or 0."""

from __future__ import annotations

import json
import subprocess

import pytest

from conftest import REPO

CHECK = REPO / "solver" / "build" / "coverage_check"


def coverage(radius: float, samples: int = 200) -> dict:
    out = subprocess.run(
        [str(CHECK), str(radius), str(samples)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return json.loads(out.stdout)


@pytest.mark.parametrize(
    ("radius", "limit"),
    [
        (2.5, 5e-3),
        (5.0, 1e-3),
        (9.75, 1e-3),
    ],  # the paper's smallest (1 um) and largest (3.9 um) at dx = 0.4 um
)
def test_summed_coverage_is_the_sphere_volume(radius, limit):
    r = coverage(radius)
    assert abs(r["worst_relative_error"]) < limit, r
    assert r["whole_cells"] > 1000 and r["whole_cells_wrong"] == 0, r


def test_coverage_at_one_lattice_spacing():
    # below the resolution the solver accepts (a/dx >= 2), still within 1% where the linear
    # estimate is 25% off
    r = coverage(1.0)
    assert abs(r["worst_relative_error"]) < 1e-2, r
    assert r["whole_cells_wrong"] == 0, r
