"""The service runs a suspension (fluid and particles, PSM) with no change of its API: submitted
over REST, run on 2 ranks by the real worker, its result bitwise the direct run's, its series
(dispersion C, segregation C_sigma) and the paper's plots served."""

from __future__ import annotations

from typing import Any

import pytest
import yaml

from lbdem.results import compare_results

from service_helpers import BASE, direct_run, job_folder, needs_solver, suspension_channel, wait_job

pytestmark = needs_solver


def suspension() -> dict[str, Any]:
    """Two species of particles in a 20 x 24 x 20 node channel between smooth walls."""
    positions = [
        2.0e-6, 3.0e-6, 2.0e-6, 1.2e-6,
        6.0e-6, 6.0e-6, 4.0e-6, 1.2e-6,
        4.0e-6, 4.8e-6, 6.4e-6, 1.6e-6,
    ]  # fmt: skip
    particles = {
        "density": 1000.0,
        "positions": positions,
        "contact": {
            "young_modulus": 1.0e7,
            "poisson_ratio": 0.3,
            "restitution": 0.8,
            "friction": 0.5,
        },
    }
    return suspension_channel("service-suspension", particles, steps=150, profile_interval=50)


@pytest.fixture(scope="module")
def finished(client: Any) -> dict[str, Any]:
    r = client.post("/jobs", json={"case": suspension(), "ranks": 2})
    assert r.status_code == 201, r.text
    return dict(wait_job(client, r.json()["id"], timeout=120))


def test_suspension_job_completes_with_its_modules(finished: dict[str, Any]) -> None:
    assert finished["status"] == "completed", finished
    assert finished["modules"] == [
        "fluid",
        "forcing",
        "psm",
        "dem",
        "explicit_particles",
        "smooth_walls",
    ]
    assert finished["progress"]["step"] == 150


def test_suspension_result_equals_the_direct_run(client: Any, finished: dict[str, Any]) -> None:
    r = client.get(f"/jobs/{finished['id']}/result")
    assert r.status_code == 200
    downloaded = BASE / "suspension.h5"
    downloaded.write_bytes(r.content)
    direct = direct_run(
        job_folder(finished["id"]) / "case.yaml", BASE / "direct-suspension", ranks=2
    )
    assert compare_results(downloaded, direct, rtol=0.0, atol=0.0) == []


def test_suspension_series_and_plots(client: Any, finished: dict[str, Any]) -> None:
    job = finished["id"]
    r = client.get(
        f"/jobs/{job}/series",
        params={"names": "step,C,C_sigma,momentum_error,hydrodynamic_force_x"},
    )
    assert r.status_code == 200, r.text
    s = r.json()["series"]
    assert s["step"][0] == 0 and s["step"][-1] == 150
    assert all(0 < c < 0.5 for c in s["C"])  # (3.2): a mean distance from the mid-plane, of W
    assert max(s["momentum_error"]) < 1e-10
    assert s["hydrodynamic_force_x"][-1] > 0  # the flow drags the particles along
    for name in ("dispersion", "segregation", "velocity_profile", "concentration_profile"):
        r = client.get(f"/jobs/{job}/plots/{name}.png")
        assert r.status_code == 200, (name, r.text)
        assert r.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_check_reports_the_coupling(client: Any) -> None:
    r = client.post("/cases/check", json={"case_yaml": yaml.safe_dump(suspension()), "ranks": 2})
    assert r.status_code == 200, r.text
    report = r.json()
    assert report["ok"] is True and "psm" in report["modules"]
    assert report["resolution"] == pytest.approx(3.0)  # a_min / dx = 1.2 um / 0.4 um
