"""Binary collisions against Hertz theory (DESIGN.md 4): restitution, contact duration and peak
overlap, sphere on sphere and sphere on a fixed wall sphere; an oblique impact with friction on a
smooth wall against Coulomb impact theory (sliding) and against an independent integration of
the same Hertz-Mindlin equations (sticking)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import run_case
from dem_cases import dry_case, estar, hertz_duration, hertz_peak_overlap, mass, series, snapshots

A = 1.0e-6
V = 0.05  # each sphere, m/s
GAP = 0.02e-6
DT = 1.0e-10
BOX = 12.0e-6


def head_on(restitution: float, steps: int = 5000, interval: int = 1000) -> dict:
    case = dry_case(
        BOX,
        BOX,
        BOX,
        walls="none",
        positions=[4e-6, 6e-6, 6e-6, A, 6e-6 + GAP, 6e-6, 6e-6, A],
        velocities=[V, 0, 0, -V, 0, 0],
        contact={"restitution": restitution},
    )
    case["dem"]["dt"] = DT
    case["run"]["steps"] = steps
    case["output"] = {"series_interval": 1, "snapshot_interval": interval}
    return case


def on_wall_sphere(restitution: float, steps: int = 5000) -> dict:
    # wall spheres of radius A on y = -A spaced 2 A: one sits under (5 um, 5 um)
    case = dry_case(
        BOX,
        BOX,
        BOX,
        walls="rough",
        positions=[5e-6, A + GAP / 10, 5e-6, A],
        velocities=[0, -V, 0],
        contact={"restitution": restitution},
    )
    case["walls"]["sphere_radius"] = A
    case["dem"]["dt"] = DT
    case["run"]["steps"] = steps
    case["output"] = {"series_interval": 1, "snapshot_interval": 1000}
    return case


@pytest.mark.parametrize("e", [0.5, 0.8, 0.95])
def test_restitution_sphere_sphere(tmp_path, e):
    run = run_case(head_on(e), tmp_path)
    assert run.returncode == 0, run.stderr
    snap = snapshots(run.result)
    v0, v1 = snap["velocity"][0], snap["velocity"][-1]
    measured = -(v1[1, 0] - v1[0, 0]) / (v0[1, 0] - v0[0, 0])
    assert measured == pytest.approx(e, rel=0.01)
    assert series(run.result)["contacts"][-1] == 0  # the collision is over


@pytest.mark.parametrize("e", [0.5, 0.8, 0.95])
def test_restitution_sphere_wall_sphere(tmp_path, e):
    run = run_case(on_wall_sphere(e), tmp_path)
    assert run.returncode == 0, run.stderr
    snap = snapshots(run.result)
    measured = -snap["velocity"][-1][0, 1] / snap["velocity"][0][0, 1]
    assert measured == pytest.approx(e, rel=0.01)


def test_duration_and_peak_overlap_sphere_sphere(tmp_path):
    run = run_case(head_on(0.99), tmp_path)
    assert run.returncode == 0, run.stderr
    s = series(run.result)
    mstar, rstar = mass(A) / 2, A / 2
    duration = np.count_nonzero(s["contacts"]) * DT
    assert duration == pytest.approx(hertz_duration(mstar, rstar, 2 * V), rel=0.02)
    assert s["max_overlap"].max() * A == pytest.approx(
        hertz_peak_overlap(mstar, rstar, 2 * V), rel=0.02
    )


def test_duration_and_peak_overlap_sphere_wall_sphere(tmp_path):
    run = run_case(on_wall_sphere(0.99), tmp_path)
    assert run.returncode == 0, run.stderr
    s = series(run.result)
    mstar, rstar = mass(A), A / 2  # a fixed wall sphere: m* = m
    duration = np.count_nonzero(s["contacts"]) * DT
    assert duration == pytest.approx(hertz_duration(mstar, rstar, V), rel=0.02)
    assert s["max_overlap"].max() * A == pytest.approx(
        hertz_peak_overlap(mstar, rstar, V), rel=0.02
    )


def hertz_mindlin_plane(vt0, vn0, e, mu, dt, steps):
    """An independent integration of one sphere on a plane with the contact law of DESIGN.md 4
    (LIGGGHTS Hertz-Mindlin, history, Coulomb): velocity Verlet, returns (v_t, v_n, w) after."""
    young, nu, rho = 1.0e7, 0.3, 1000.0
    es, gs = young / (2 * (1 - nu**2)), young / (4 * (2 - nu) * (1 + nu))
    m = rho * 4 / 3 * math.pi * A**3
    inertia = 0.4 * m * A * A
    beta = math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)
    x, y, w = 0.0, A + GAP / 10, 0.0  # contact at y = 0, n from the sphere into the wall = -y
    vx, vy, s = vt0, -vn0, 0.0

    def force(y, vx, vy, w, s):
        d = A - y
        if d <= 0:
            return 0.0, 0.0, 0.0, 0.0
        sq = math.sqrt(A * d)
        kn, sn, st = 4 / 3 * es * sq, 2 * es * sq, 8 * gs * sq
        gn = -2 * math.sqrt(5 / 6) * beta * math.sqrt(sn * m)
        gt = -2 * math.sqrt(5 / 6) * beta * math.sqrt(st * m)
        # wall (B) relative to sphere (A) at the contact, n = (0, -1): v_B - v_A - a w x n
        vrel_n = vy  # (0 - vy) . (0, -1)
        vrel_t = -(
            vx + A * w
        )  # tangential, along x (contact point speed of the sphere is vx + a w)
        fn = kn * d - gn * vrel_n
        s_new = s + vrel_t * dt
        ft = -st * s_new
        if abs(ft) > mu * abs(fn):
            ft = math.copysign(mu * abs(fn), ft)
            s_new = -ft / st
        else:
            ft -= gt * vrel_t
        # on the sphere: -F (normal: +fn along +y; tangential: -ft along x); torque -a n x (-Ft)
        return -ft, fn, -A * ft, s_new

    fx, fy, tz, _ = force(y, vx, vy, w, s)
    for _ in range(steps):
        vx += 0.5 * dt * fx / m
        vy += 0.5 * dt * fy / m
        w += 0.5 * dt * tz / inertia
        x += dt * vx
        y += dt * vy
        fx, fy, tz, s = force(y, vx, vy, w, s)
        if A - y <= 0:
            s = 0.0
        vx += 0.5 * dt * fx / m
        vy += 0.5 * dt * fy / m
        w += 0.5 * dt * tz / inertia
    return vx, vy, w


def oblique(tmp_path, vt0, vn0, e, mu, steps=5000):
    case = dry_case(
        BOX,
        BOX,
        BOX,
        walls="smooth",
        positions=[6e-6, A + GAP / 10, 6e-6, A],
        velocities=[vt0, -vn0, 0],
        contact={"restitution": e, "friction": mu},
    )
    case["dem"]["dt"] = DT
    case["run"]["steps"] = steps
    case["output"] = {"series_interval": 100, "snapshot_interval": steps}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    snap = snapshots(run.result)
    return snap["velocity"][-1][0], snap["angular_velocity"][-1][0]


def test_oblique_sliding_matches_coulomb_impact(tmp_path):
    """Gross sliding (v_t / v_n far above 7/2 mu (1 + e)): the tangential impulse is mu (1 + e) m
    v_n, so v_t' = v_t - mu (1 + e) v_n and w' = -5 mu (1 + e) v_n / (2 a)."""
    e, mu, vn0, vt0 = 0.9, 0.1, 0.05, 0.2
    v, w = oblique(tmp_path, vt0, vn0, e, mu)
    assert v[1] == pytest.approx(e * vn0, rel=0.01)
    assert v[0] == pytest.approx(vt0 - mu * (1 + e) * vn0, rel=0.01)
    assert w[2] == pytest.approx(-5 * mu * (1 + e) * vn0 / (2 * A), rel=0.02)
    rebound = math.degrees(math.atan2(v[0], v[1]))
    assert rebound == pytest.approx(
        math.degrees(math.atan2(vt0 - mu * (1 + e) * vn0, e * vn0)), abs=0.3
    )


def test_oblique_sticking_matches_independent_integration(tmp_path):
    """Small incidence (v_t / v_n below the sliding limit): the tangential spring sticks and the
    rebound differs from Coulomb sliding; the solver matches an independent integration of the
    same Hertz-Mindlin law, and the spin stays below the sliding value."""
    e, mu, vn0, vt0 = 0.9, 0.5, 0.05, 0.02
    v, w = oblique(tmp_path, vt0, vn0, e, mu)
    ref = hertz_mindlin_plane(vt0, vn0, e, mu, DT, 5000)
    assert ref[1] > 0.8 * vn0  # it bounced
    assert v[0] == pytest.approx(ref[0], rel=0.01, abs=1e-5)
    assert v[1] == pytest.approx(ref[1], rel=0.01)
    assert w[2] == pytest.approx(ref[2], rel=0.01)
    sliding_spin = 5 * mu * (1 + e) * vn0 / (2 * A)
    assert abs(w[2]) < 0.5 * sliding_spin


def test_overlap_guard_stops_the_run_unstable(tmp_path):
    """stability.max_overlap below the Hertz peak overlap of the impact (0.76% of a): the run stops
    with status unstable and exit code 3, keeping the rows written so far."""
    case = head_on(0.8)
    case["stability"] = {"max_overlap": 0.005}
    run = run_case(case, tmp_path)
    assert run.returncode == 3, run.stderr
    s = series(run.result)
    assert s["max_overlap"][-1] > 0.005 and s["max_overlap"][:-1].max() <= 0.005
    end = run.events()[-1]
    assert end["status"] == "unstable" and "above stability.max_overlap = 0.005" in end["message"]


@pytest.mark.parametrize("walls", ["smooth", "rough"])
def test_resting_sphere_static_hertz_overlap(tmp_path, walls):
    """A sphere settling under gravity on a plane (R* = a) or on top of a wall sphere (R* = a/2):
    once the damped bounce has died out, m g = 4/3 E* sqrt(R* d) d, so
    d = (3 m g / (4 E* sqrt(R*)))^(2/3)."""
    g = 1.0e4
    x = 6e-6 if walls == "smooth" else 5e-6  # on top of a wall sphere's centre (5 um, 5 um)
    case = dry_case(
        BOX, BOX, BOX, walls=walls, positions=[x, A, x, A], contact={"restitution": 0.5}
    )
    case["particles"]["gravity"] = [0.0, -g, 0.0]
    case["dem"]["dt"] = 1e-9
    case["run"]["steps"] = 20000
    case["output"] = {"series_interval": 1000}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    s = series(run.result)
    rstar = A if walls == "smooth" else A / 2
    d = (3 * mass(A) * g / (4 * estar() * math.sqrt(rstar))) ** (2 / 3)
    assert s["max_overlap"][-1] * A == pytest.approx(d, rel=0.005)
    assert s["kinetic_energy"][-1] < 1e-6 * mass(A) * g * d  # at rest
