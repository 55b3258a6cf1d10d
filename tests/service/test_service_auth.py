"""API keys, against the API under uvicorn with two keys configured."""

from __future__ import annotations

import httpx

from service_helpers import API_KEYS, needs_solver, tiny_case, wait_job

pytestmark = needs_solver

ALICE = {"X-API-Key": API_KEYS[0]}
BOB = {"X-API-Key": API_KEYS[1]}


def test_missing_and_wrong_keys(api_url: str) -> None:
    with httpx.Client(base_url=api_url, timeout=30) as c:
        for method, path in (("GET", "/jobs"), ("POST", "/jobs"), ("POST", "/cases/check")):
            r = c.request(method, path, json={"case": tiny_case()})
            assert r.status_code == 401, (method, path)
            assert "missing API key" in r.json()["detail"]
            r = c.request(method, path, json={"case": tiny_case()}, headers={"X-API-Key": "nope"})
            assert r.status_code == 403 and r.json()["detail"] == "invalid API key"
        r = c.get("/jobs/0123456789abcdef0123456789abcdef", headers={"X-API-Key": API_KEYS[0][:-1]})
        assert r.status_code == 403
        assert c.get("/health").status_code == 200  # health needs no key


def test_each_job_visible_only_to_its_key(api_url: str) -> None:
    with httpx.Client(base_url=api_url, timeout=30) as c:
        r = c.post("/jobs", json={"case": tiny_case(steps=40)}, headers=ALICE)
        assert r.status_code == 201, r.text
        job_id = r.json()["id"]
        job = wait_job(c, job_id, headers=ALICE)
        assert job["status"] == "completed"
        for path in ("", "/result", "/series", "/log", "/plots/mean_velocity.png"):
            assert c.get(f"/jobs/{job_id}{path}", headers=ALICE).status_code == 200, path
            r = c.get(f"/jobs/{job_id}{path}", headers=BOB)
            assert r.status_code == 404 and r.json()["detail"] == "Job not found", path
        assert job_id in [j["id"] for j in c.get("/jobs", headers=ALICE).json()["data"]]
        assert job_id not in [j["id"] for j in c.get("/jobs", headers=BOB).json()["data"]]
        assert c.delete(f"/jobs/{job_id}", headers=BOB).status_code == 404
        assert c.get(f"/jobs/{job_id}", headers=ALICE).status_code == 200
        assert c.delete(f"/jobs/{job_id}", headers=ALICE).status_code == 204
