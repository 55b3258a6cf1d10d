"""particles.hydrodynamic_radius: fitted (solver/src/coupling/radius.h, issue 22 item 3): the
coupling covers a + delta(tau, a/dx) dx^2 / a, delta fitted to the drag of a simple cubic array
at c = 0.122 over tau = 0.6 to 1.5 and a/dx = 2.5 to 8 (cases/verification/small_particles.py,
docs/verification/small_particles.md). Held here on a reference the fit did not see, the array
at c = 0.065 (Sangani & Acrivos), at two tau the fit did not see either (0.85 and 1.25), and at
the smallest a/dx it takes; and refused outside the range it was fitted on."""

from __future__ import annotations

import json
import sys

import pytest
import yaml
from test_case_refusals import refused, suspension_case

from conftest import REPO, run_case

sys.path.insert(0, str(REPO / "cases" / "verification"))
import verify  # noqa: E402

DECAY = 0.6  # small_particles.py's run length: within 0.1% of verify.py's full length


@pytest.mark.parametrize("tau", [0.85, 1.25])
@pytest.mark.parametrize(
    ("a_dx", "tolerance"),
    # small_particles.md: +0.94% and +1.79% at a/dx = 4, +2.41% and +3.73% at 2.5, where one
    # radius cannot meet both arrays (the fit's, c = 0.122, is within 0.6% there)
    [(4.0, 0.02), (2.5, 0.04)],
)
@pytest.mark.usefixtures("solver")
def test_fitted_radius_on_an_unseen_array_and_tau(tmp_path, tau, a_dx, tolerance):
    """The drag of the array at c = 0.065 (L = 4 a) against Sangani & Acrivos within the
    tolerance with the fitted radius, where the contact radius is several times further off
    (-10% to -40%: the fitted radius is what brings it there, not the case)."""
    fitted = verify.drag_array(a_dx, tmp_path / "fitted", "fitted", tau, box=4.0, decay=DECAY)
    contact = verify.drag_array(a_dx, tmp_path / "contact", "contact", tau, box=4.0, decay=DECAY)
    # steady: the last change of <u> over a fiftieth of the run; the tail of the decay is a few
    # times that, far below the tolerance
    assert fitted.extra["steady"] < 1e-4 and contact.extra["steady"] < 1e-4
    assert abs(fitted.error) < tolerance, (fitted, contact)
    assert contact.error < -0.08, contact  # the PSM's own error at the contact radius
    assert abs(contact.error) > 4 * abs(fitted.error)


@pytest.mark.usefixtures("solver")
def test_a_number_is_the_cases_own_constant(tmp_path):
    """hydrodynamic_radius: 1.07 covers what calibrated covers (a + 1.07 dx^2 / a): the same drag
    to the last digit at tau = 1; and the same number runs at a tau where calibrated is refused."""
    named = verify.drag_array(4.0, tmp_path / "named", "calibrated", decay=0.2)
    number = verify.drag_array(4.0, tmp_path / "number", 1.07, decay=0.2)
    assert number.error == named.error
    other_tau = verify.drag_array(4.0, tmp_path / "tau", 1.07, 0.8, decay=0.2)
    assert other_tau.error != named.error


def fitted_case(tau: float = 1.0, radius: float = 1.0e-6) -> dict:
    case = suspension_case(radius=radius, hydrodynamic_radius="fitted")
    case["lattice"]["tau"] = tau
    return case


@pytest.mark.parametrize("tau", [0.55, 1.6])
def test_fitted_radius_refused_outside_its_tau(tmp_path, tau):
    msg = refused(tmp_path, fitted_case(tau=tau))
    assert (
        "particles.hydrodynamic_radius = fitted: delta(tau, a/dx) is fitted for lattice.tau in "
        f"[0.6, 1.5], and lattice.tau = {tau:g}; use a tau in that range or hydrodynamic_radius: "
        "contact"
    ) in msg


def test_fitted_radius_refused_below_its_smallest_a_dx(tmp_path):
    # a = 0.9 um at dx = 0.4 um: a/dx = 2.25 < 2.5; the message names the dx that would pass
    msg = refused(tmp_path, fitted_case(radius=0.9e-6))
    assert (
        "particles.hydrodynamic_radius = fitted: delta(tau, a/dx) is fitted for a/dx of at least "
        "2.5, and the smallest particles' a_min / dx = 2.25 (radius 9e-07 m); lattice.dx at most "
        "3.6e-07 m, or hydrodynamic_radius: contact"
    ) in msg


@pytest.mark.parametrize("k", [-7.0, 1.0e12])
def test_a_constant_beyond_one_lattice_spacing_is_refused(tmp_path, k):
    # a/dx = 2.5: k dx^2 / a moves the radius by k / 2.5 dx, at most one spacing
    msg = refused(tmp_path, suspension_case(hydrodynamic_radius=k))
    assert (
        f"particles.hydrodynamic_radius = {k:g}: moves the smallest particles' radius by k dx / "
        f"a_min = {k / 2.5:.4g} dx; a correction must stay within one lattice spacing, "
        "|k| <= a_min / dx = 2.5"
    ) in msg


def test_contact_is_the_default_and_fitted_refuses_below_its_range(tmp_path):
    """A suspension that names no radius covers the contact radius (no radius module in the
    -check report); the fitted one, asked for, is refused below a/dx = 2.5, naming the range.
    fitted is not the default: a dense rough-walled suspension goes unstable with it (below)."""
    case = suspension_case()
    assert "hydrodynamic_radius" not in case["particles"]
    check = run_case(case, tmp_path / "check", args=("-check",))
    assert check.returncode == 0, check.stderr
    modules = json.loads(check.stdout)["modules"]
    assert "fitted_radius" not in modules and "calibrated_radius" not in modules
    msg = refused(tmp_path / "small", suspension_case(radius=0.9e-6, hydrodynamic_radius="fitted"))
    assert (
        "particles.hydrodynamic_radius = fitted: delta(tau, a/dx) is fitted for a/dx of at least "
        "2.5" in msg
    )


def test_the_paper_cases_pin_the_contact_radius():
    """cases/paper holds the paper's runs, whose PSM covers the contact radius: every file says so,
    so that the default (fitted) does not change them."""
    files = sorted((REPO / "cases" / "paper").rglob("*.yaml"))
    assert len(files) >= 30
    unpinned = [
        f.name
        for f in files
        if yaml.safe_load(f.read_text())["particles"].get("hydrodynamic_radius") != "contact"
    ]
    assert not unpinned, unpinned


@pytest.mark.usefixtures("solver")
@pytest.mark.parametrize("radius", ["fitted", "calibrated"])
def test_a_larger_hydrodynamic_radius_keeps_the_suspensions_mass(tmp_path, radius):
    """A neutrally buoyant suspension (phi = 0.065, a/dx = 3) under G accelerates at G / rho,
    fluid and particle, with a hydrodynamic radius larger than a: the internal mass takes out
    the fluid of the particle's own volume and leaves the shell out to a_h with the particle
    (solver/PSM.md). Taking out the shell too gave +2.3% (fitted) and +2.7% (calibrated)."""
    r = verify.suspension(3, tmp_path, radius)
    assert abs(r.error) < 1e-4, r
    assert abs(r.extra["particle_error"]) < 1e-3, r
