"""The slurm launcher against a real one-host Slurm (slurmctld, slurmd, munged from Debian),
a real Redis, a real Celery worker and the API under uvicorn: submit, progress, a result
bitwise the local launcher's, cancel, a killed worker, Slurm's time limit, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import pytest

from lbdem.launchers import srun_has_pmix
from lbdem.results import compare_results

from service_helpers import (
    BASE,
    ENV,
    LONG_STEPS,
    VENV_BIN,
    FolderSampler,
    free_port,
    needs_solver,
    processes_in,
    reference_run,
    slurm_job_of,
    tiny_case,
    wait_job,
    wait_running,
    wait_until,
)

pytestmark = needs_solver

DATA = BASE / "slurm-data"
#: The Slurm side of the service: its own Redis database, data folder and queue.
SLURM_ENV = {
    "LBDEM_REDIS_URL": ENV["LBDEM_REDIS_URL"].rsplit("/", 1)[0] + "/1",
    "LBDEM_DATA_DIR": str(DATA),
    "LBDEM_QUEUE": "lbdem-slurm",
    "LBDEM_LAUNCHER": "slurm",
    "LBDEM_SLURM_POLL_INTERVAL": "0.3",
    # The one-host cluster's ranks share two cores with the rest of the suite. mpirun's
    # --oversubscribe makes Open MPI's waiting ranks yield; ranks srun starts are not told, and
    # spin: a loaded host (load 11-13) stretched the 3-s two-rank run past the service's 120 s
    # limit (test_submit_progress_result_bitwise_the_local_launchers, stopped, not completed).
    "OMPI_MCA_mpi_yield_when_idle": "1",
}
#: About 3 s of solver time on 2 ranks.
SHORT = tiny_case(steps=60_000, name="slurmed", output={"series_interval": 500})


def folder_of(job_id: str) -> Path:
    return DATA / "jobs" / job_id


def slurm(*args: str) -> str:
    out = subprocess.run(list(args), capture_output=True, text=True, timeout=30, check=True)
    return out.stdout


def slurm_job(slurm_id: str) -> dict[str, str]:
    """``scontrol show job`` as a dict."""
    text = slurm("scontrol", "show", "job", "-o", slurm_id)
    return dict(item.split("=", 1) for item in text.split() if "=" in item)


def slurm_jobs_of(job_id: str) -> list[str]:
    """The live Slurm jobs of one service job (by the name the launcher gives them)."""
    return slurm("squeue", "-h", "-n", f"lbdem-{job_id}", "-o", "%i").split()


@pytest.fixture(scope="module")
def slurm_worker(
    slurm_cluster: dict[str, str], redis_server: Any, worker_class: Any
) -> Iterator[Any]:
    import redis

    os.environ.update(slurm_cluster)  # squeue, scontrol here find the test cluster
    db = redis.Redis.from_url(SLURM_ENV["LBDEM_REDIS_URL"])
    w = worker_class(db, env={**SLURM_ENV, **slurm_cluster}, tag="slurm")
    w.start()
    yield w
    w.stop()
    left = slurm("squeue", "-h", "-o", "%i %j %T")
    leftover = [p for job in (DATA / "jobs").iterdir() for p in processes_in(job)]
    if left.strip() or leftover:
        subprocess.run(["scancel", "--user", str(os.getuid())], timeout=30, check=False)
    assert not left.strip(), f"Slurm jobs left after the tests: {left}"
    assert not leftover, f"solver processes left after the Slurm tests: {leftover}"


@pytest.fixture(scope="module")
def slurm_api(slurm_worker: Any, slurm_cluster: dict[str, str]) -> Iterator[Any]:
    """The API under uvicorn, queueing to the Slurm worker."""
    import httpx

    port = free_port()
    log = open(BASE / "uvicorn-slurm.log", "wb")  # noqa: SIM115
    proc = subprocess.Popen(
        [str(VENV_BIN / "uvicorn"), "lbdem.api.main:app", "--host", "127.0.0.1"]
        + ["--port", str(port)],
        cwd=BASE,
        env={**os.environ, **ENV, **SLURM_ENV, **slurm_cluster},
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    with httpx.Client(base_url=url, timeout=60) as c:

        def up() -> bool:
            try:
                return c.get("/health").status_code in (200, 503)
            except httpx.HTTPError:
                return False

        wait_until(up, 30, what="uvicorn (slurm)")
        c.url = url  # type: ignore[attr-defined]
        yield c
    os.killpg(proc.pid, signal.SIGTERM)
    proc.wait(timeout=15)
    log.close()


def first_progress_after(log: str, mark: str = "resuming from") -> int:
    """The first progress step the solver reported after the mark in the log."""
    resumed = log[log.index(mark) :]
    return int(
        next(json.loads(line)["step"] for line in resumed.splitlines() if '"progress"' in line)
    )


def series_bytes(path: Path) -> dict[str, bytes]:
    with h5py.File(path, "r") as f:
        return {n: f["series"][n][...].tobytes() for n in f["series"] if n != "wall_time"}


def test_submit_progress_result_bitwise_the_local_launchers(
    slurm_api: Any, client: Any, record_property: Any
) -> None:
    t0 = time.monotonic()
    slurm_id = slurm_api.post("/jobs", json={"case": SHORT, "ranks": 2}).json()["id"]
    running = wait_running(slurm_api, slurm_id)
    # Progress comes from the solver's output file that Slurm writes.
    assert 0 < running["progress"]["step"] < SHORT["run"]["steps"]
    attempt = running["attempts"][0]
    assert attempt["launcher"] == "slurm" and attempt["launcher_id"].isdigit()
    info = slurm_job(attempt["launcher_id"])
    assert info["JobName"] == f"lbdem-{slurm_id}"
    assert info["NumTasks"] == "2"
    assert info["WorkDir"] == str(folder_of(slurm_id))
    # run.max_wall_time (the service's 120 s here) plus the 10 s slack, in whole minutes.
    assert info["TimeLimit"] == "00:03:00"
    # Its ranks spinning (before SLURM_ENV's yield_when_idle), three niced processes on the two
    # cores made this 60.2 s and a load of 11-13 over 120 s; yielding, 8.3 s beside a CI run and
    # a study (local launcher 14.0 s). The service's 120 s limit bounds it.
    job = wait_job(slurm_api, slurm_id, timeout=150)
    slurm_latency = time.monotonic() - t0
    assert job["status"] == "completed", job
    assert job["exit_code"] == 0 and job["progress"]["step"] == 60_000
    [attempt] = job["attempts"]
    assert (attempt["outcome"], attempt["exit_code"]) == ("completed", 0)
    assert attempt["started_at"] <= attempt["ended_at"]
    assert slurm_job(attempt["launcher_id"])["JobState"] == "COMPLETED"
    assert processes_in(folder_of(slurm_id)) == []

    t0 = time.monotonic()
    local_id = client.post("/jobs", json={"case": SHORT, "ranks": 2}).json()["id"]
    local = wait_job(client, local_id, timeout=60)
    local_latency = time.monotonic() - t0
    assert local["status"] == "completed" and local["attempts"][0]["launcher"] == "local"
    record_property("submit_to_completed_s", {"slurm": slurm_latency, "local": local_latency})
    print(f"submit to completed: slurm {slurm_latency:.2f} s, local {local_latency:.2f} s")

    mine = folder_of(slurm_id) / "result.h5"
    theirs = BASE / "data" / "jobs" / local_id / "result.h5"
    assert compare_results(mine, theirs) == []
    a, b = series_bytes(mine), series_bytes(theirs)
    assert len(a) > 5 and a == b
    # The same files: the log has the solver's lines and the batch script's exit line.
    log = (folder_of(slurm_id) / "solver.log").read_text()
    assert any(x.startswith("$ sbatch --parsable --job-name=lbdem-") for x in log.splitlines()[:2])
    # srun starts the ranks through pmix; without it the batch job runs mpirun (said here).
    inside = "$ srun --mpi=pmix " if srun_has_pmix("srun") else "$ mpirun "
    assert inside in log and log.rstrip().endswith("# exit 0")
    assert slurm_api.get(f"/jobs/{slurm_id}/log").text == log
    # What the launcher adds: submit to completed for a 20-step job, each way.
    for name, c in (("slurm", slurm_api), ("local", client)):
        t0 = time.monotonic()
        tiny = c.post("/jobs", json={"case": tiny_case(steps=20)}).json()["id"]
        assert wait_job(c, tiny, timeout=60)["status"] == "completed"
        print(f"20-step job, submit to completed: {name} {time.monotonic() - t0:.2f} s")


def test_cancel_ends_the_slurm_job_and_leaves_no_process(slurm_api: Any) -> None:
    job_id = slurm_api.post("/jobs", json={"case": tiny_case(steps=LONG_STEPS), "ranks": 2}).json()[
        "id"
    ]
    job = wait_running(slurm_api, job_id)
    slurm_id = job["attempts"][0]["launcher_id"]
    folder = folder_of(job_id)
    wait_until(lambda: len(processes_in(folder)) >= 2, 10, what="2 ranks in the job's folder")
    t0 = time.monotonic()
    assert slurm_api.delete(f"/jobs/{job_id}").status_code == 202
    job = wait_job(slurm_api, job_id, timeout=30)
    assert job["status"] == "cancelled", job
    assert job["message"].startswith("cancelled by request at step")
    assert time.monotonic() - t0 < 10
    assert processes_in(folder) == []
    assert slurm_jobs_of(job_id) == []
    # The solver was asked to stop (SIGTERM): it checkpointed and exited 4.
    assert slurm_job(slurm_id)["JobState"] == "FAILED"
    assert job["exit_code"] == 4 and job["attempts"][0]["exit_code"] == 4


def test_killed_worker_attempt_is_ended_by_its_slurm_id_and_resumed(
    slurm_api: Any, slurm_worker: Any
) -> None:
    # About 10 s of stepping here: the first attempt must still run when the restarted worker
    # looks for it (the worker takes 2 to 5 s to start under load).
    case = tiny_case(steps=250_000, name="killme", output={"series_interval": 500})
    case["output"]["checkpoint_interval"] = 10_000
    job_id = slurm_api.post("/jobs", json={"case": case}).json()["id"]
    folder = folder_of(job_id)
    with FolderSampler(folder, slurm_job_of) as sampler:
        job = wait_until(
            lambda: (
                (j := slurm_api.get(f"/jobs/{job_id}").json())["progress"]["step"] > 25_000 and j
            ),
            60,
            what="two checkpoints written",
        )
        first = job["attempts"][0]["launcher_id"]
        slurm_worker.kill()
        # The batch job does not depend on its worker: it runs on.
        assert slurm_job(first)["JobState"] == "RUNNING"
        slurm_worker.start()
        job = wait_job(slurm_api, job_id, timeout=90)
    assert job["status"] == "completed", job
    assert [a["outcome"] for a in job["attempts"]] == ["worker lost", "completed"]
    second = job["attempts"][1]["launcher_id"]
    assert first != second and second.isdigit()
    assert sampler.samples > 50 and sampler.most == 1
    log = (folder / "solver.log").read_text()
    assert f"ended the Slurm job left by a lost attempt: {first}: True" in log
    assert "attempt 2: resuming from result.h5.checkpoint.h5" in log
    assert first_progress_after(log) > 20_000  # from a checkpoint, not from step 0
    assert processes_in(folder) == [] and slurm_jobs_of(job_id) == []
    direct = reference_run(case, "slurm-direct-kill")
    assert compare_results(folder / "result.h5", direct) == []  # whole, and bitwise


def test_slurm_time_limit_stops_the_job_and_resume_goes_on(slurm_api: Any) -> None:
    case = tiny_case(steps=5_000_000, name="timeout", output={"series_interval": 5000})
    job_id = slurm_api.post("/jobs", json={"case": case}).json()["id"]
    job = wait_running(slurm_api, job_id)
    slurm_id = job["attempts"][0]["launcher_id"]
    assert slurm_job(slurm_id)["TimeLimit"] == "00:03:00"
    # What a partition limit or an administrator does: Slurm's smallest limit, one minute.
    slurm("scontrol", "update", f"JobId={slurm_id}", "TimeLimit=1")
    job = wait_job(slurm_api, job_id, timeout=150)
    assert job["status"] == "stopped", job
    assert job["message"].startswith(f"Slurm job {slurm_id} reached its time limit (TIMEOUT")
    assert job["message"].endswith("; resumable from its checkpoint")
    folder = folder_of(job_id)
    log = (folder / "solver.log").read_text()
    assert job["exit_code"] == 4, log[-4000:]  # the solver caught Slurm's SIGTERM and checkpointed
    assert slurm_job(slurm_id)["JobState"] == "TIMEOUT"
    assert (folder / "result.h5.checkpoint.h5").stat().st_size > 0
    assert processes_in(folder) == []
    stopped_at = job["progress"]["step"]
    assert 0 < stopped_at < 5_000_000
    # lbdem resume ID: queued again, and it goes on from the checkpoint in a new batch job.
    cli = subprocess.run(
        [str(VENV_BIN / "lbdem"), "resume", job_id, "--url", slurm_api.url],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert (cli.returncode, cli.stdout.strip()) == (0, "queued"), cli.stderr
    job = wait_until(
        lambda: (
            (j := slurm_api.get(f"/jobs/{job_id}").json())["status"] == "running"
            and j["progress"]["step"] > stopped_at
            and j
        ),
        60,
        what="the resumed attempt's progress",
    )
    assert len(job["attempts"]) == 2 and job["attempts"][1]["launcher_id"] != slurm_id
    log = (folder / "solver.log").read_text()
    assert "attempt 2: resuming from result.h5.checkpoint.h5" in log
    assert slurm_api.delete(f"/jobs/{job_id}").status_code == 202
    job = wait_job(slurm_api, job_id, timeout=30)
    assert job["status"] == "cancelled"
    assert [a["exit_code"] for a in job["attempts"]] == [4, 4]
    assert processes_in(folder) == [] and slurm_jobs_of(job_id) == []


def test_cancelled_in_slurm_by_someone_else_is_stopped(slurm_api: Any) -> None:
    job_id = slurm_api.post("/jobs", json={"case": tiny_case(steps=LONG_STEPS)}).json()["id"]
    job = wait_running(slurm_api, job_id)
    slurm_id = job["attempts"][0]["launcher_id"]
    slurm("scancel", slurm_id)  # not through the service
    job = wait_job(slurm_api, job_id, timeout=30)
    assert job["status"] == "stopped", job
    assert job["message"].startswith(
        f"Slurm job {slurm_id} was cancelled outside the service (CANCELLED)"
    )
    assert processes_in(folder_of(job_id)) == []
    assert slurm_api.delete(f"/jobs/{job_id}").status_code == 204  # a stopped job is removed


def test_node_failure_runs_the_attempt_again_from_its_checkpoint(slurm_api: Any) -> None:
    case = tiny_case(steps=250_000, name="nodefail", output={"series_interval": 500})
    case["output"]["checkpoint_interval"] = 10_000
    job_id = slurm_api.post("/jobs", json={"case": case}).json()["id"]
    folder = folder_of(job_id)
    job = wait_until(
        lambda: (j := slurm_api.get(f"/jobs/{job_id}").json())["progress"]["step"] > 25_000 and j,
        60,
        what="two checkpoints written",
    )
    first = job["attempts"][0]["launcher_id"]
    node = slurm("sinfo", "-h", "-N", "-o", "%N").split()[0]
    # The node goes down under the running job: Slurm ends it as NODE_FAIL (and, with
    # ReturnToService=2, takes the node back as soon as its slurmd answers).
    slurm("scontrol", "update", f"NodeName={node}", "State=DOWN", "Reason=lbdem-test")
    try:
        job = wait_job(slurm_api, job_id, timeout=90)
    finally:
        if "down" in slurm("sinfo", "-h", "-N", "-o", "%T"):
            slurm("scontrol", "update", f"NodeName={node}", "State=RESUME")
    assert slurm_job(first)["JobState"] == "NODE_FAIL"
    assert job["status"] == "completed", job
    assert [a["outcome"] for a in job["attempts"]] == [
        f"lost: Slurm job {first} ended by Slurm (NODE_FAIL)",
        "completed",
    ]
    assert [a["exit_code"] for a in job["attempts"]] == [None, 0]  # killed, no exit of its own
    log = (folder / "solver.log").read_text()
    assert f"attempt 1: Slurm job {first} ended by Slurm (NODE_FAIL); running it again" in log
    assert "attempt 2: resuming from result.h5.checkpoint.h5" in log
    assert first_progress_after(log) > 20_000  # from a checkpoint, not from step 0
    assert processes_in(folder) == [] and slurm_jobs_of(job_id) == []
    direct = reference_run(case, "slurm-direct-nodefail")
    assert compare_results(folder / "result.h5", direct) == []


def test_a_submission_waits_for_a_slurm_controller_that_is_away(
    slurm_api: Any, slurm_cluster: dict[str, str]
) -> None:
    """slurmctld stops (a crash, an upgrade) just before a job is submitted: sbatch gives up
    with "Unable to contact slurm controller", the launcher tries again, and once slurmctld is
    back the job runs to its end in one attempt. Last in this file: the controller it restarts
    recovers its state (the jobs of the tests before) from the state folder."""
    import psutil

    conf = slurm_cluster["SLURM_CONF"]
    pid_file = Path(conf).parent / "slurmctld.pid"
    controller = psutil.Process(int(pid_file.read_text()))
    controller.terminate()  # SIGTERM: slurmctld saves its state and exits
    controller.wait(timeout=30)
    try:
        job_id = slurm_api.post("/jobs", json={"case": tiny_case(steps=200)}).json()["id"]
        log = folder_of(job_id) / "solver.log"
        wait_until(
            lambda: log.exists() and "trying again in" in log.read_text(),
            60,
            what="sbatch to fail and be tried again",
        )
    finally:
        subprocess.run(
            ["/usr/sbin/slurmctld", "-i", "-f", conf],
            env={**os.environ, **slurm_cluster},
            check=True,
            timeout=60,
        )
        wait_until(
            lambda: (
                subprocess.run(
                    ["sinfo", "-h", "-N", "-o", "%t"],
                    capture_output=True,
                    text=True,
                    timeout=30,
                    check=False,
                ).stdout.strip()
                in ("idle", "mix", "alloc")
            ),
            60,
            what="slurmctld back, the node answering",
        )
    job = wait_job(slurm_api, job_id, timeout=120)
    assert job["status"] == "completed", job
    assert [a["outcome"] for a in job["attempts"]] == ["completed"]
    text = log.read_text()
    [busy, *_] = [x for x in text.splitlines() if "trying again in" in x]
    assert (
        "sbatch: Slurm is busy (sbatch exited 1: sbatch: error: Batch job submission failed:"
        in busy
    )
    assert "Unable to contact slurm controller" in busy and busy.endswith("(try 1)")
    assert text.count("$ sbatch ") == 1 and len(slurm_jobs_of(job_id)) == 0
    assert slurm_job(job["attempts"][0]["launcher_id"])["JobState"] == "COMPLETED"
