"""Stiff and extreme cases (issue 9): each either runs stably, with physical results, or is
refused by -check before it starts, naming the criterion, the value and what would pass.
Elsewhere: a run that diverges on purpose stops at the guard with exit 3 and its rows kept
(test_run_control.py); the widest distribution of the paper, P2 with a_max / a_min = 3.9,
runs in test_psm_suspension.py and in the paper's cases (test_paper_cases.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_dem_collision import head_on
from test_packing import PSDS

from conftest import channel_case, read_result, run_case
from dem_cases import dry_case, series, snapshots
from suspension_cases import CONTACT, DX, NU, RHO

CS = 1 / math.sqrt(3)
P2 = PSDS["weibull"]


def check(tmp_path, case, *args):
    run = run_case(case, tmp_path, args=("-check", *args))
    return run.returncode, json.loads(run.stdout)


def finite(result) -> bool:
    """Every series finite, but eta_s, which is G W^2 / (12 <u>) and infinite while <u> = 0."""
    return all(
        np.isfinite(np.asarray(v, dtype=float)).all()
        for k, v in result.series.items()
        if k not in ("wall_time", "eta_s")
    )


@pytest.mark.parametrize("tau", [0.505, 2.0])
def test_extreme_relaxation_times_stay_stable_and_physical(tmp_path, tau):
    """tau = 0.505 (warned: BGK near its limit) and tau = 2: a channel of n = 8 nodes run to its
    steady state. BGK with halfway bounce-back solves Poiseuille flow exactly up to a wall slip
    (2/3)(Lambda - 3/16) G dx^2 / (rho nu), Lambda = (tau - 1/2)^2 (Ginzburg & d'Humieres 2003);
    with the midpoint average of the parabola the mean velocity is G W^2 / (12 rho nu) times
    1 + (8 Lambda - 1) / n^2: -1.6 % at tau = 0.505, +26.6 % at tau = 2."""
    n, nu_l, lam = 8, (tau - 0.5) / 3, (tau - 0.5) ** 2
    steps = int(math.ceil(1.5 * n**2 / nu_l))  # 1.5 W^2 / nu: the slowest mode decays as e^-15
    case = channel_case(ny=n, nx=2, nz=2, tau=tau, gradient=2.0e4, steps=steps)
    case["output"] = {"series_interval": steps // 10, "profile_interval": steps, "profile_bins": n}
    code, report = check(tmp_path / "check", case)
    assert code == 0 and (report["warnings"] != []) == (tau < 0.55)
    run = run_case(case, tmp_path / "run")
    assert run.returncode == 0, run.stderr
    r = read_result(run.result)
    assert finite(r)
    exact = 2.0e4 * (n * DX) ** 2 / (12 * RHO * NU) * (1 + (8 * lam - 1) / n**2)
    assert r.series["mean_velocity"][-1] == pytest.approx(exact, rel=2e-4)
    assert abs(r.series["mass_error"]).max() < 1e-12


def test_mach_just_under_and_just_over_the_limit(tmp_path):
    """G set so that the expected centreline G W^2 / (8 rho nu) is Mach 0.29, then 0.31."""
    dt = (1 / 6) * DX**2 / NU  # c_s^2 (tau - 1/2) dx^2 / nu at tau = 1
    width = 16 * DX

    def gradient(mach: float) -> float:
        u = mach * CS * DX / dt  # m/s
        return u * 8 * RHO * NU / width**2

    code, report = check(tmp_path / "under", channel_case(gradient=gradient(0.29)))
    assert code == 0 and report["mach"] == pytest.approx(0.29, rel=1e-9)
    code, report = check(tmp_path / "over", channel_case(gradient=gradient(0.31)))
    assert code == 2
    assert report["errors"] == [
        f"fluid.pressure_gradient = {gradient(0.31):g}: expected Mach number 0.31 exceeds "
        "stability.max_mach = 0.3"
    ]


def test_paper_densest_case_runs_stably_scaled_down(tmp_path):
    """The paper's phi = 0.55 at G = 16 MPa/m (section 3.2) between rough walls, scaled to a
    16 um channel: -check accepts it (Krieger-Dougherty Mach estimate) and 60 steps of the dense
    suspension stay finite, below Mach 0.3, with overlaps under the guard."""
    case = channel_case(gradient=1.6e7, walls="rough", steps=60)
    case["domain"] = {"length": 16e-6, "width": 16e-6, "depth": 16e-6}
    case["particles"] = {"volume_fraction": 0.55, "density": RHO, "psd": P2, "contact": CONTACT}
    case["dem"] = {"substeps": "auto"}
    case["output"] = {"series_interval": 10, "profile_interval": 60, "profile_bins": 8}
    code, report = check(tmp_path / "check", case)
    assert code == 0, report["errors"]
    run = run_case(case, tmp_path / "run", ranks=2)
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    assert finite(read_result(run.result))
    assert s["max_mach"].max() < 0.3 and s["max_overlap"].max() < 0.1
    assert s["particles_outside"].max() == 0


def test_stiff_contacts_need_substeps(tmp_path):
    """Contacts 100 times stiffer than the default (E = 1e9 Pa) at the paper's step, dt =
    2.667e-8 s: one step per DEM step is refused, naming the ratio and the 6 substeps that pass;
    with dem.substeps: auto the head-on collision keeps its restitution (0.8 within 3 %), and
    within 0.2 % at stability.max_dem_dt_ratio = 0.1 (29 substeps)."""
    case = head_on(0.8, steps=40, interval=40)
    case["particles"]["contact"]["young_modulus"] = 1.0e9
    case["dem"]["dt"] = 2.6667e-8
    code, report = check(tmp_path / "check", case)
    assert code == 2 and len(report["errors"]) == 1
    message = report["errors"][0]
    assert message.startswith(
        "dem.dt = 2.6667e-08: dt_DEM/dt_max = 2.854 with dem.substeps = 1 exceeds "
        "stability.max_dem_dt_ratio = 0.5"
    )
    assert "dem.substeps: 6 (or auto) would give 0.4757" in message
    case["dem"]["substeps"] = "auto"
    for ratio, tolerance in ((0.5, 0.03), (0.1, 0.002)):
        case["stability"] = {"max_dem_dt_ratio": ratio}
        run = run_case(case, tmp_path / f"run{ratio}")
        assert run.returncode == 0, run.stderr
        snap = snapshots(run.result)
        v0, v1 = snap["velocity"][0], snap["velocity"][-1]
        assert -(v1[1, 0] - v1[0, 0]) / (v0[1, 0] - v0[0, 0]) == pytest.approx(0.8, rel=tolerance)


@pytest.mark.parametrize(("radius", "warned"), [(1.0e-6, False), (0.8e-6, True)])
def test_smallest_resolutions_run_and_conserve_momentum(tmp_path, radius, warned):
    """a/dx = 2.5 (the paper's smallest particles) and 2.0 (the floor, warned): a sphere in a
    forced channel runs 100 steps with fluid plus particle momentum balanced to round-off."""
    case = channel_case(nx=16, nz=16, gradient=1.0e6, steps=100)
    case["particles"] = {
        "density": RHO,
        "positions": [3.2e-6, 3.2e-6, 3.2e-6, radius],
        "contact": CONTACT,
        "hydrodynamic_radius": "contact",  # the default, fitted, is refused below a/dx = 2.5
    }
    case["output"]["series_interval"] = 10
    code, report = check(tmp_path / "check", case)
    assert code == 0 and report["resolution"] == pytest.approx(radius / DX)
    assert bool(report["warnings"]) == warned
    run = run_case(case, tmp_path / "run")
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    assert abs(s["momentum_error"]).max() < 1e-12
    assert s["hydrodynamic_force_x"][-1] > 0  # the flow drags the sphere along x


def test_particle_started_touching_a_wall_sphere(tmp_path):
    """A particle placed in contact with a wall sphere (centre a_w + a above the wall spheres'
    centres, on top of one) under a flow: the contact and the flow stay bounded."""
    case = channel_case(nx=20, ny=20, nz=20, gradient=1.0e6, walls="rough", steps=100)
    # wall spheres of a_w = 1 um on y = -1 um, centred 2 a_w apart from x = z = a_w
    case["particles"] = {
        "density": RHO,
        "positions": [5.0e-6, 1.0e-6, 5.0e-6, 1.0e-6],
        "contact": CONTACT,
    }
    case["walls"]["sphere_radius"] = 1.0e-6
    case["dem"] = {"substeps": "auto"}
    case["output"]["series_interval"] = 10
    case["output"]["profile_bins"] = 10
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    s = read_result(run.result).series
    assert finite(read_result(run.result))
    assert s["max_overlap"].max() < 0.1 and s["particles_outside"].max() == 0


def test_long_dense_dry_run_keeps_energy_and_overlaps_bounded(tmp_path):
    """1e5 steps of a dense frictional packing (phi = 0.5, periodic, random velocities by a
    kick of gravity first): kinetic plus elastic energy never grows without a source (the
    contacts dissipate), and the overlaps stay under the guard."""
    case = dry_case(
        8e-6,
        8e-6,
        8e-6,
        walls="none",
        volume_fraction=0.5,
        psd={"type": "monodisperse", "radius": 1.0e-6},
    )
    case["dem"]["dt"] = 1.0e-9
    case["run"]["steps"] = 100_000
    case["output"] = {"series_interval": 1000}
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    s = series(run.result)
    energy = s["kinetic_energy"] + s["elastic_energy"] + s["rotational_energy"]
    assert np.isfinite(energy).all() and (np.diff(energy) <= 1e-12 * energy.max() + 1e-30).all()
    assert s["max_overlap"].max() < 0.1
