"""The paper's P2 suspension (Weibull, 1 to 3.9 um, phi = 0.3) between rough walls at the paper's
resolution (dx = 0.4 um, tau = 1, G = 2 MPa/m), scaled down in length, depth and width (16 um,
so that the flow develops within the 2000 steps: W^2 / (pi^2 nu) is 1000 steps): it runs stably,
conserves momentum, and flows with a profile blunter than the clear fluid's parabola at the same
G, the shear-thickened suspension's signature (the paper's figure 4)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from conftest import REPO, channel_case, read_result, run_case

DX = 0.4e-6


def p2_case() -> dict:
    return yaml.safe_load((REPO / "cases" / "scaled" / "p2-phi030.yaml").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    suspension = run_case(p2_case(), tmp_path_factory.mktemp("p2"), ranks=2, timeout=600)
    assert suspension.returncode == 0, suspension.stderr
    clear = channel_case(ny=40, nx=40, nz=40, gradient=2.0e6, steps=2000)
    clear["output"] = {"series_interval": 100, "profile_interval": 500, "profile_bins": 10}
    fluid = run_case(clear, tmp_path_factory.mktemp("clear"), ranks=2)
    assert fluid.returncode == 0, fluid.stderr
    return read_result(suspension.result), read_result(fluid.result)


def test_p2_runs_stably_and_conserves_momentum(runs):
    r, _ = runs
    s = r.series
    assert r.attrs["status"] == "completed" and s["step"][-1] == 2000
    assert np.all(s["momentum_error"] < 1e-10) and np.all(s["mass_error"] < 1e-12)
    assert s["max_overlap"].max() < 0.1 and s["particles_outside"].max() == 0
    assert s["max_mach"].max() < 0.05
    # the resolution is the paper's: the smallest particles 2.5 dx
    assert r.lattice["dx"] == DX and len(s["C_j"][0]) == 30


def test_p2_flows_blunter_than_the_clear_fluid(runs):
    suspension, fluid = runs
    u_s, u_f = suspension.profiles["velocity"][-1], fluid.profiles["velocity"][-1]
    ratio_fluid = u_f.max() / u_f.mean()
    ratio_suspension = u_s.max() / u_s.mean()
    assert ratio_fluid == pytest.approx(
        1.5, rel=0.03
    )  # the developed parabola: u_max = 3/2 <u> (of the bins)
    assert ratio_suspension < ratio_fluid - 0.15, (ratio_suspension, ratio_fluid)
    # and slower: a higher bulk viscosity eta_s = G W^2 / (12 <u>)
    assert suspension.series["eta_s"][-1] > 1.3 * fluid.series["eta_s"][-1]
