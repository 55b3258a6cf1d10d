"""Load: 50 concurrent submissions, one worker: all complete, in order, none lost or doubled."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import httpx

from service_helpers import API_KEYS, job_folder, needs_solver, tiny_case, wait_until

pytestmark = needs_solver

JOBS = 50
KEY = {"X-API-Key": API_KEYS[1]}


def test_fifty_concurrent_submissions(api_url: str) -> None:
    def submit(i: int) -> httpx.Response:
        with httpx.Client(base_url=api_url, headers=KEY, timeout=120) as c:
            return c.post("/jobs", json={"case": tiny_case(steps=20, name=f"load-{i}")})

    with ThreadPoolExecutor(max_workers=16) as pool:
        responses = list(pool.map(submit, range(JOBS)))
    assert [r.status_code for r in responses] == [201] * JOBS, [r.text for r in responses]
    ids = {r.json()["id"] for r in responses}
    assert len(ids) == JOBS

    with httpx.Client(base_url=api_url, headers=KEY, timeout=30) as c:

        def all_ended() -> list[dict[str, object]] | None:
            jobs = [
                j for j in c.get("/jobs", params={"limit": 1000}).json()["data"] if j["id"] in ids
            ]
            ended = [
                j for j in jobs if j["status"] in ("completed", "failed", "cancelled", "unstable")
            ]
            return jobs if len(ended) == JOBS else None

        jobs = wait_until(all_ended, 180, interval=0.5, what="50 jobs to end")
    assert len(jobs) == JOBS
    failed = [(j["seq"], j["message"]) for j in jobs if j["status"] != "completed"]
    assert failed == []
    # The list is in order of submission (seq); the one worker ran them in that order, each
    # once, one after the other.
    seqs = [j["seq"] for j in jobs]
    assert seqs == sorted(seqs) and len(set(seqs)) == JOBS
    created = [j["created_at"] for j in jobs]
    assert created == sorted(created)
    assert all(len(j["attempts"]) == 1 for j in jobs)
    for before, after in zip(jobs, jobs[1:], strict=False):
        assert before["finished_at"] <= after["attempts"][0]["started_at"], (before, after)
    for j in jobs:
        log = (job_folder(j["id"]) / "solver.log").read_text()
        assert log.count('"event": "start"') == 1 and log.count("$ mpirun") == 1
        assert j["progress"]["step"] == 20
