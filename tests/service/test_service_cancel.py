"""Cancel: a running job ends cancelled with no solver process left; a queued one never runs."""

from __future__ import annotations

import time
from typing import Any

from service_helpers import (
    LONG_STEPS,
    job_folder,
    needs_solver,
    processes_in,
    tiny_case,
    wait_job,
    wait_running,
    wait_until,
)

pytestmark = needs_solver


def test_cancel_running_job_kills_the_tree(client: Any) -> None:
    r = client.post("/jobs", json={"case": tiny_case(steps=LONG_STEPS), "ranks": 2})
    job_id = r.json()["id"]
    try:
        cancel_running(client, job_id)
    finally:
        client.delete(f"/jobs/{job_id}")


def cancel_running(client: Any, job_id: str) -> None:
    job = wait_running(client, job_id)
    assert 0 < job["progress"]["fraction"] < 1 and job["progress"]["eta_seconds"] > 0
    folder = job_folder(job_id)
    # mpirun plus two ranks run in the job's folder.
    wait_until(lambda: len(processes_in(folder)) >= 3, 10, what="mpirun and 2 ranks")
    # The result can be read while the solver writes it (SWMR), but not downloaded yet.
    growing = client.get(f"/jobs/{job_id}/series", params={"names": "step,L_over_W"})
    assert growing.status_code == 200 and growing.json()["rows"] > 0
    assert client.get(f"/jobs/{job_id}/plots/L_over_W.png").status_code == 200
    r = client.get(f"/jobs/{job_id}/result")
    assert r.status_code == 409 and "running" in r.json()["detail"]
    r = client.delete(f"/jobs/{job_id}")
    assert r.status_code == 202 and r.json()["cancel_requested"] is True
    t0 = time.monotonic()
    job = wait_job(client, job_id, timeout=30)
    assert job["status"] == "cancelled"
    assert job["message"].startswith("cancelled by request at step")
    assert time.monotonic() - t0 < 15
    assert processes_in(folder) == []
    assert job["attempts"][-1]["outcome"] == "cancelled"
    # The partial result stays readable, and the log has the solver's own stop.
    assert job["result_available"] is True
    assert client.get(f"/jobs/{job_id}/series", params={"names": "step"}).json()["rows"] > 0
    assert client.get(f"/jobs/{job_id}/result").status_code == 200


def test_cancel_queued_job_never_runs(client: Any) -> None:
    blocker = client.post("/jobs", json={"case": tiny_case(steps=LONG_STEPS)}).json()["id"]
    try:
        queued_job_never_runs(client, blocker)
    finally:
        client.delete(f"/jobs/{blocker}")  # never leave a long job for the next tests


def queued_job_never_runs(client: Any, blocker: str) -> None:
    wait_running(client, blocker)
    queued = client.post("/jobs", json={"case": tiny_case(steps=100)}).json()["id"]
    r = client.delete(f"/jobs/{queued}")
    assert r.status_code == 200
    assert r.json()["status"] == "cancelled"
    assert r.json()["message"] == "cancelled before it started"
    assert client.delete(f"/jobs/{blocker}").status_code == 202
    assert wait_job(client, blocker)["status"] == "cancelled"
    # The worker takes the cancelled job's message next and drops it.
    marker = client.post("/jobs", json={"case": tiny_case(steps=20)}).json()["id"]
    assert wait_job(client, marker)["status"] == "completed"
    job = client.get(f"/jobs/{queued}").json()
    assert job["status"] == "cancelled" and job["attempts"] == [] and job["started_at"] is None
    assert not (job_folder(queued) / "result.h5").exists()
    assert not (job_folder(queued) / "solver.log").exists()


def test_wall_time_limit_stops_the_solver(client: Any) -> None:
    case = tiny_case(steps=LONG_STEPS, run={"max_wall_time": 1.0})
    r = client.post("/jobs", json={"case": case})
    assert r.status_code == 201
    job = wait_job(client, r.json()["id"], timeout=60)
    assert job["status"] == "stopped"  # exit 4: resumable from its checkpoint
    assert job["exit_code"] == 4
    assert job["attempts"][-1]["exit_code"] == 4
    assert job["message"].startswith("stopped at step ")
    assert "max_wall_time reached" in job["message"]
    assert 0 < job["progress"]["step"] < LONG_STEPS
    assert processes_in(job_folder(job["id"])) == []
    # What it wrote before the stop stays readable.
    rows = client.get(f"/jobs/{job['id']}/series", params={"names": "step"}).json()["rows"]
    assert rows > 0
