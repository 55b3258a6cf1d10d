"""Conservation laws: a fully periodic box under a body force, and a decaying shear wave."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import channel_case, read_result, run_case

RHO, NU, G = 1000.0, 1.0e-6, 1.0e5


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    case = channel_case(ny=8, nx=4, nz=4, walls="none", gradient=G, steps=3000)
    case["output"].update(series_interval=10)
    run = run_case(case, tmp_path_factory.mktemp("box"), name="box.yaml")
    assert run.returncode == 0, run.stderr
    return read_result(run.result)


def test_box_accelerates_as_the_force_says(box):
    """With no walls, <u>(t) = G t / rho exactly: the applied impulse, nothing else."""
    s = box.series
    assert np.max(np.abs(s["mean_velocity"] / (G * s["time"] / RHO) - 1)) <= 1e-12
    assert np.max(s["momentum_error"]) <= 1e-12
    assert np.max(s["mass_error"]) <= 1e-12


def test_length_travelled_is_the_sum_of_mean_velocity(box):
    """L (3.4) = sum over steps of <u> dt; with <u>_k = k G dt / rho this is
    G dt^2 n (n + 1) / (2 rho)."""
    s = box.series
    dt = box.lattice["dt"]
    n = s["step"].astype(float)
    width = 8 * box.lattice["dx"]
    assert np.allclose(
        s["L_over_W"], G * dt * dt * n * (n + 1) / (2 * RHO) / width, rtol=1e-12, atol=0
    )


def test_no_pressure_gradient_means_no_force_series(tmp_path):
    """A scene gets only what it needs: without G there is no Re_c or eta_s (they divide by G)."""
    case = channel_case(ny=8, gradient=0.0, walls="none", steps=20)
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    result = read_result(run.result)
    assert "Re_c" not in result.series and "eta_s" not in result.series
    assert "forcing" not in run.events()[0]["modules"]
    assert np.all(result.series["mean_velocity"] == 0.0)  # fluid at rest stays exactly at rest


def shear_wave(tmp_path, ny: int, amplitude: float = 1.0e-3):
    dx = 0.2e-6
    case = channel_case(ny=ny, nx=2, nz=2, dx=dx, walls="none", gradient=0.0, steps=1)
    case["fluid"]["initial"] = {"type": "shear_wave", "amplitude": amplitude, "wavenumber": 1}
    width = ny * dx
    decay_time = width * width / (4 * np.pi**2 * NU)  # 1 / (nu k^2)
    case["run"] = {"time": 1.5 * decay_time}
    case["output"].update(profile_interval=100, series_interval=100)
    run = run_case(case, tmp_path / f"wave{ny}")
    assert run.returncode == 0, run.stderr
    return read_result(run.result), width


def test_shear_wave_decays_at_the_viscous_rate(tmp_path):
    """u_x = U sin(k y) decays as exp(-nu k^2 t) (BGK: nu = c_s^2 (tau - 1/2) dx^2 / dt)."""
    result, width = shear_wave(tmp_path, ny=32)
    y, u = result.profiles["y"], result.profiles["velocity"]
    t = result.profiles["step"] * result.lattice["dt"]
    k = 2 * np.pi / width
    amplitude = 2 / len(y) * u @ np.sin(k * y)  # projection on the mode
    late = t > 0.2 * t[-1]  # past the start-up layer of the equilibrium initial state
    rate = -np.polyfit(t[late], np.log(amplitude[late]), 1)[0]
    assert rate == pytest.approx(NU * k * k, rel=0.01)
    # momentum of a shear wave is zero and stays zero; mass too
    assert np.max(result.series["mass_error"]) <= 1e-12
    assert np.max(np.abs(result.series["mean_velocity"])) <= 1e-15
