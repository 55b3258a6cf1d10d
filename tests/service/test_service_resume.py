"""Jobs that stop and resume (local launcher): exit 4 is `stopped`, POST /jobs/{id}/resume goes
on from the checkpoint in the same result file, a refused checkpoint runs from the start, and
every job gets a checkpoint interval."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest
import yaml

from lbdem.results import compare_results

from service_helpers import (
    job_folder,
    needs_solver,
    processes_in,
    reference_run,
    tiny_case,
    wait_job,
    wait_running,
)

pytestmark = needs_solver

#: About 3 s of solver time on one rank.
CASE = tiny_case(steps=60_000, name="resumable", output={"series_interval": 500})


@pytest.fixture(scope="module")
def reference() -> Path:
    return reference_run(CASE, "direct-resume")


def stop_with_sigterm(client: Any) -> dict[str, Any]:
    """Submit CASE and SIGTERM its solver mid-run (as a user or the system would)."""
    job_id = client.post("/jobs", json={"case": CASE}).json()["id"]
    wait_running(client, job_id)
    folder = job_folder(job_id)
    ranks = [p for p in processes_in(folder) if Path(f"/proc/{p}/comm").read_text() == "lbdem\n"]
    assert len(ranks) == 1
    os.kill(ranks[0], signal.SIGTERM)
    job = wait_job(client, job_id, timeout=30)
    assert job["status"] == "stopped", job
    assert job["exit_code"] == 4
    assert job["message"].startswith("stopped at step ")
    assert "stopped by a signal" in job["message"]
    [attempt] = job["attempts"]
    assert (attempt["outcome"], attempt["exit_code"]) == ("stopped", 4)
    assert attempt["launcher"] == "local" and attempt["launcher_id"].isdigit()
    assert attempt["started_at"] <= attempt["ended_at"]
    assert (folder / "result.h5.checkpoint.h5").stat().st_size > 0
    assert processes_in(folder) == []
    return dict(job)


def first_progress_after_resume(log: str) -> int:
    resumed = log[log.index("resuming from") :]
    return int(
        next(json.loads(line)["step"] for line in resumed.splitlines() if '"progress"' in line)
    )


def test_stopped_job_resumes_from_its_checkpoint(client: Any, reference: Path) -> None:
    job = stop_with_sigterm(client)
    job_id, stopped_at = job["id"], job["progress"]["step"]
    assert client.get(f"/jobs/{job_id}/result").status_code == 200  # what it has so far
    r = client.post(f"/jobs/{job_id}/resume")
    assert r.status_code == 202
    assert r.json()["status"] == "queued"
    assert r.json()["message"] == "queued to resume from its checkpoint"
    job = wait_job(client, job_id, timeout=60)
    assert job["status"] == "completed", job
    assert [(a["outcome"], a["exit_code"]) for a in job["attempts"]] == [
        ("stopped", 4),
        ("completed", 0),
    ]
    log = (job_folder(job_id) / "solver.log").read_text()
    assert "attempt 2: resuming from result.h5.checkpoint.h5" in log
    assert "-restart result.h5.checkpoint.h5" in log
    assert first_progress_after_resume(log) >= stopped_at > 0
    # One result file, continued: bitwise the run that never stopped.
    assert compare_results(job_folder(job_id) / "result.h5", reference) == []
    r = client.post(f"/jobs/{job_id}/resume")
    assert r.status_code == 409 and "this one is completed" in r.json()["detail"]


def test_refused_checkpoint_runs_from_the_start(client: Any, reference: Path) -> None:
    job = stop_with_sigterm(client)
    job_id = job["id"]
    (job_folder(job_id) / "result.h5.checkpoint.h5").write_bytes(b"not a checkpoint\n" * 64)
    assert client.post(f"/jobs/{job_id}/resume").status_code == 202
    job = wait_job(client, job_id, timeout=60)
    assert job["status"] == "completed", job
    assert job["message"].endswith(
        "; the solver refused the checkpoint (lbdem: error: -restart result.h5.checkpoint.h5: "
        "not an HDF5 file, or damaged), so it ran from the start"
    )
    assert [(a["outcome"], a["exit_code"]) for a in job["attempts"]] == [
        ("stopped", 4),
        ("checkpoint refused", 2),
        ("completed", 0),
    ]
    log = (job_folder(job_id) / "solver.log").read_text()
    assert log.count('"event": "start"') == 2  # the first run and the one from the start
    assert compare_results(job_folder(job_id) / "result.h5", reference) == []


def test_every_job_gets_a_checkpoint_interval(client: Any) -> None:
    from lbdem.config import settings

    assert settings.checkpoint_interval == 10_000
    for given, expected in ((None, 10_000), (0, 0), (500, 500)):
        case = tiny_case(steps=20)
        if given is not None:
            case["output"]["checkpoint_interval"] = given
        r = client.post("/jobs", json={"case": case})
        assert r.status_code == 201, r.text
        job = wait_job(client, r.json()["id"])
        assert job["status"] == "completed"
        ran = yaml.safe_load((job_folder(job["id"]) / "case.yaml").read_text())
        assert ran["output"]["checkpoint_interval"] == expected
        r = client.post(f"/jobs/{job['id']}/resume")
        assert r.status_code == 409
