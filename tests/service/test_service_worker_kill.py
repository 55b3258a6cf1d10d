"""A worker killed mid-job: the job still ends completed with a whole result, and never runs
twice at once."""

from __future__ import annotations

import json
import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from lbdem.results import compare_results, read_attributes

from service_helpers import (
    BASE,
    FolderSampler,
    job_folder,
    needs_solver,
    processes_in,
    reference_run,
    session_of,
    tiny_case,
    wait_job,
    wait_running,
    wait_until,
)

pytestmark = needs_solver

#: About 10 s of solver time: long enough to be killed and still be running when the lease ends.
CASE = tiny_case(steps=250_000, name="killme", output={"series_interval": 500})


@pytest.fixture(scope="module")
def reference() -> Path:
    """The case run once directly with mpirun."""
    return reference_run(CASE, "direct-kill")


def check_recovered(job: dict[str, Any], reference: Path, sampler: FolderSampler) -> None:
    assert job["status"] == "completed", job
    assert [a["attempt"] for a in job["attempts"]] == [1, 2]
    assert [a["outcome"] for a in job["attempts"]] == ["worker lost", "completed"]
    first, second = job["attempts"]
    assert first["ended_at"] <= second["started_at"]
    assert sampler.samples > 50 and sampler.most == 1
    folder = job_folder(job["id"])
    log = (folder / "solver.log").read_text()
    # The lost attempt's solver either ended by itself (mpirun aborts once the pipe to its dead
    # worker breaks) or was ended by the next attempt before it started its own.
    assert "ended the solver left by a lost attempt: False" not in log
    assert log.count('"event": "start"') == 2
    result = folder / "result.h5"
    assert read_attributes(result)["status"] == "completed"
    assert compare_results(result, reference) == []  # whole, and bitwise the direct run
    assert processes_in(folder) == []


def test_pool_process_killed_mid_job(client: Any, reference: Path) -> None:
    job_id = client.post("/jobs", json={"case": CASE}).json()["id"]
    with FolderSampler(job_folder(job_id), session_of) as sampler:
        job = wait_running(client, job_id)
        os.kill(job["attempts"][0]["pid"], signal.SIGKILL)
        job = wait_job(client, job_id, timeout=90)
    check_recovered(job, reference, sampler)


def test_killed_mid_job_resumes_from_its_checkpoint(client: Any, reference: Path) -> None:
    case = {**CASE, "output": {**CASE["output"], "checkpoint_interval": 10_000}}
    job_id = client.post("/jobs", json={"case": case}).json()["id"]
    folder = job_folder(job_id)
    with FolderSampler(folder, session_of) as sampler:
        job = wait_until(
            lambda: (j := client.get(f"/jobs/{job_id}").json())["progress"]["step"] > 25_000 and j,
            60,
            what="two checkpoints written",
        )
        os.kill(job["attempts"][0]["pid"], signal.SIGKILL)
        job = wait_job(client, job_id, timeout=90)
    check_recovered(job, reference, sampler)
    log = (folder / "solver.log").read_text()
    assert "attempt 2: resuming from result.h5.checkpoint.h5" in log
    assert log.splitlines()[-1] == "# exit 0"
    second = log[log.index("resuming from") :]
    assert "-restart result.h5.checkpoint.h5" in second
    first_step = next(
        json.loads(line)["step"] for line in second.splitlines() if '"progress"' in line
    )
    assert first_step > 20_000  # it went on from a checkpoint, not from step 0


@pytest.fixture
def restartable(worker: Any) -> Iterator[Any]:
    yield worker
    if worker.proc is None or worker.proc.poll() is not None:
        worker.start()


def test_whole_worker_killed_mid_job(client: Any, restartable: Any, reference: Path) -> None:
    job_id = client.post("/jobs", json={"case": CASE}).json()["id"]
    folder = job_folder(job_id)
    with FolderSampler(folder, session_of) as sampler:
        wait_running(client, job_id)
        restartable.kill()
        assert processes_in(folder), "the solver outlives its worker (own session)"
        restartable.start()
        job = wait_job(client, job_id, timeout=90)
    check_recovered(job, reference, sampler)


def test_queued_job_whose_message_was_lost_still_runs(client: Any, redis_server: Any) -> None:
    from datetime import UTC, datetime, timedelta

    from lbdem.config import settings
    from lbdem.jobs import JobRecord, JobStore

    # A record on disk with no message anywhere: what an API crash between writing the
    # record and queueing it leaves, or a Redis that lost its data.
    store = JobStore(settings.data_dir)
    job_id = store.new_id()
    old = datetime.now(UTC) - timedelta(minutes=5)  # (the store stamps updated_at itself)
    case = yaml.safe_dump({**tiny_case(steps=100), "run": {"steps": 100, "max_wall_time": 60.0}})
    store.create(
        JobRecord(
            id=job_id,
            seq=int(redis_server.incr("lbdem:seq")),
            name="orphan",
            status="queued",
            created_at=old,
            updated_at=old,
            owner="anonymous",
        ),
        {"case.yaml": case.encode()},
    )
    job = wait_job(client, job_id, timeout=30)
    assert job["status"] == "completed" and job["progress"]["step"] == 100
    assert [a["outcome"] for a in job["attempts"]] == ["completed"]
    assert (
        "queued without a message; requeued"
        in (BASE / "worker2.log").read_text() + (BASE / "worker1.log").read_text()
    )


def test_broken_job_folder_fails_with_the_reason(client: Any, redis_server: Any) -> None:
    from datetime import UTC, datetime

    from lbdem.config import settings
    from lbdem.jobs import JobRecord, JobStore
    from lbdem.worker.tasks import run_job

    store = JobStore(settings.data_dir)
    job_id = store.new_id()
    t = datetime.now(UTC)
    store.create(
        JobRecord(
            id=job_id,
            seq=int(redis_server.incr("lbdem:seq")),
            name="broken",
            status="queued",
            created_at=t,
            updated_at=t,
            owner="anonymous",
        ),
        {"case.yaml": b"name: broken\nnot: a case\n"},
    )
    run_job.apply_async((job_id,), queue=settings.queue)
    job = wait_job(client, job_id, timeout=30)
    assert job["status"] == "failed"
    assert job["message"].startswith("worker error: CaseError(")
    assert "domain" in job["message"] and "not" in job["message"]
    assert [a["outcome"] for a in job["attempts"]] == ["failed"]
