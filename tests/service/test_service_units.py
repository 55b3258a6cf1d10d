"""The pieces without the worker: schema, job store, reader of files still being written."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import yaml
from redis.exceptions import LockError

from lbdem.jobs import JobRecord, JobStore
from lbdem.results import compare_results, read_profiles, read_series
from lbdem.schema import CaseError, load_yaml, read_case_file, safe_name, validate_case

from service_helpers import tiny_case, wait_until


def test_schema_accepts_the_tiny_case_and_keeps_only_given_keys() -> None:
    case = validate_case(tiny_case())
    assert case.nodes() == 8 * 16 * 4
    again = yaml.safe_load(case.to_yaml())
    assert again == tiny_case()  # nothing added: the solver's defaults stay its own
    # YAML 1.1 reads 4e-7 (no dot) as a string; the schema still takes it as a number.
    text = yaml.safe_dump(tiny_case()).replace("4.0e-07", "4e-7")
    assert read_case_file(text).lattice.dx == pytest.approx(4e-7)


def test_schema_errors_carry_every_path() -> None:
    bad = tiny_case(run={"steps": -1}, walls={"type": "smooth", "sphere_radius": 1e-6})
    bad["particles"] = {"volume_fraction": 0.3, "psd": {"type": "weibull", "shape": 1}}
    with pytest.raises(CaseError) as err:
        validate_case(bad)
    locs = {".".join(map(str, e["loc"])) for e in err.value.errors}
    assert "case.run.steps" in locs
    assert "case.walls" in locs  # sphere_radius only for rough walls
    assert {"case.particles.psd.weibull.scale", "case.particles.psd.weibull.min_radius"} <= locs
    with pytest.raises(CaseError, match="give at least one of steps"):
        validate_case(tiny_case(run={"steps": None}) | {"run": {}})


def test_yaml_errors() -> None:
    with pytest.raises(CaseError, match="line 2, column 4"):
        load_yaml("a: 1\nb: : 2\n")
    with pytest.raises(CaseError, match="aliases are not allowed"):
        load_yaml("a: &x [1]\nb: *x\n")
    with pytest.raises(CaseError, match="a case must be a mapping"):
        validate_case(["not", "a", "mapping"])


def test_safe_name() -> None:
    assert safe_name("../../etc/passwd") == "etc_passwd"
    assert safe_name("p2 phi=0.30 (g2)") == "p2_phi_0.30_g2"
    assert safe_name("...") == "case"
    assert len(safe_name("x" * 500)) == 64


def record(job_id: str, seq: int) -> JobRecord:
    t = datetime.now(UTC)
    return JobRecord(
        id=job_id, seq=seq, name="n", status="queued", created_at=t, updated_at=t, ranks=1
    )


def test_a_job_goes_through_its_states_only_by_the_transitions(tmp_path: Path) -> None:
    """queued -stop-> stopped -resume-> queued -start-> running -finish-> completed, each
    field as the transition's docstring in lbdem.jobs says (the record as GET /jobs shows)."""
    from lbdem import jobs

    store = JobStore(tmp_path)
    job_id = store.new_id()
    store.create(record(job_id, 1), {})
    seen = [store.update(job_id, jobs.stop)]
    seen.append(store.update(job_id, lambda r: jobs.resume(r, has_checkpoint=False)))
    seen.append(store.update(job_id, jobs.start))
    seen.append(store.update(job_id, lambda r: jobs.finish(r, "completed", "done", 0)))
    assert [(r.status, r.message, r.exit_code) for r in seen] == [
        ("stopped", "stopped before it started; resume queues it", None),
        ("queued", "queued to run again from the start (it left no checkpoint)", None),
        ("running", "", None),
        ("completed", "done", 0),
    ]
    assert [r.finished_at is None for r in seen] == [False, True, True, False]


def test_resuming_a_job_that_is_not_stopped_is_refused_and_changes_nothing(
    tmp_path: Path,
) -> None:
    from lbdem import jobs

    store = JobStore(tmp_path)
    job_id = store.new_id()
    store.create(record(job_id, 1), {})
    store.update(job_id, jobs.start)
    done = store.update(job_id, lambda r: jobs.finish(r, "completed", "done", 0))
    with pytest.raises(jobs.IllegalTransition) as refused:
        store.update(job_id, lambda r: jobs.resume(r, has_checkpoint=True))
    assert str(refused.value) == "only a stopped job can be resumed; this one is completed"
    assert (refused.value.job_id, refused.value.status) == (job_id, "completed")
    after = store.get(job_id)
    assert after is not None and after.model_dump() == done.model_dump()


def test_a_cancelled_job_is_not_finished_again_by_its_worker(tmp_path: Path) -> None:
    """The API cancels a queued job; a late delivery's end (failed, say) must not replace it."""
    from lbdem import jobs

    store = JobStore(tmp_path)
    job_id = store.new_id()
    store.create(record(job_id, 1), {})
    cancelled = store.update(job_id, jobs.cancel)
    assert (cancelled.status, cancelled.message) == ("cancelled", "cancelled before it started")
    with pytest.raises(jobs.IllegalTransition) as refused:
        store.update(job_id, lambda r: jobs.finish(r, "failed", "worker error", None))
    assert (
        str(refused.value)
        == "only a queued or running job can become failed; this one is cancelled"
    )
    with pytest.raises(jobs.IllegalTransition, match="can be stopped; this one is cancelled$"):
        store.update(job_id, jobs.stop)
    with pytest.raises(ValueError, match=r"^status = 'running': not an end state"):
        jobs.finish(record(job_id, 1), "running", "")
    after = store.get(job_id)
    assert after is not None and after.model_dump() == cancelled.model_dump()


def test_store_is_atomic_and_serialises_updates(tmp_path: Path) -> None:
    store = JobStore(tmp_path)
    job_id = store.new_id()
    store.create(record(job_id, 1), {"case.yaml": b"name: x\n"})

    # 8 threads x 25 read-modify-write updates under the job's lock: none is lost.
    def bump() -> None:
        for _ in range(25):
            store.update(job_id, lambda r: setattr(r.progress, "step", r.progress.step + 1))

    # Meanwhile a reader never sees a half-written record.
    stop, seen = threading.Event(), []

    def read() -> None:
        while not stop.is_set():
            got = store.get(job_id)
            assert got is not None
            seen.append(got.progress.step)

    reader = threading.Thread(target=read)
    reader.start()
    threads = [threading.Thread(target=bump) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stop.set()
    reader.join()
    final = store.get(job_id)
    assert final is not None and final.progress.step == 200
    assert seen == sorted(seen) and len(seen) > 10
    assert sorted(p.name for p in store.folder(job_id).iterdir()) == [
        "case.yaml",
        "job.json",
        "job.lock",
    ]  # no temporary files left


def test_store_refuses_path_like_ids_and_orders_by_seq(tmp_path: Path) -> None:
    store = JobStore(tmp_path)
    for bad in ("../x", "..", "a" * 31, "A" * 32, "/etc/passwd", "0" * 32 + "/.."):
        with pytest.raises(ValueError):
            store.folder(bad)
        assert store.get(bad) is None
    ids = [store.new_id() for _ in range(3)]
    for seq, job_id in zip((3, 1, 2), ids, strict=True):
        store.create(record(job_id, seq), {})
    assert [r.seq for r in store.all()] == [1, 2, 3]
    assert "owner" not in record(ids[0], 1).public().model_dump()


WRITER = """
import sys, time, h5py, numpy as np
path, rows = sys.argv[1], int(sys.argv[2])
swmr = sys.argv[3] == "swmr"
with h5py.File(path, "w", libver="latest" if swmr else "earliest", locking=False) as f:
    f.attrs["status"] = "running"
    s = f.create_group("series")
    p = f.create_group("profiles")
    p["y"] = np.linspace(0, 1, 4)
    names = ("step", "mean_velocity")
    for n in names:
        s.create_dataset(n, shape=(0,), maxshape=(None,), dtype="f8", chunks=(64,))
        s[n].attrs["unit"] = "1"
    p.create_dataset("step", shape=(0,), maxshape=(None,), dtype="f8", chunks=(8,))
    p.create_dataset("velocity", shape=(0, 4), maxshape=(None, 4), dtype="f8", chunks=(8, 4))
    if swmr:  # as the solver writes: single writer, multiple readers
        f.swmr_mode = True
    for i in range(rows):
        for n in names:       # one series after the other: a reader may see them unequal
            s[n].resize((i + 1,))
            s[n][i] = i
            f.flush()
        p["step"].resize((i + 1,)); p["step"][i] = i
        p["velocity"].resize((i + 1, 4)); p["velocity"][i] = i
        f.flush()
        time.sleep(0.002)
    f.attrs["status"] = "completed"
"""


@pytest.mark.parametrize("mode", ["swmr", "plain"])
def test_reader_follows_a_file_being_written(tmp_path: Path, mode: str) -> None:
    path = tmp_path / "growing.h5"
    rows = 600
    writer = subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(rows), mode])
    try:
        deadline = time.monotonic() + 30
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        counts = []
        while writer.poll() is None and time.monotonic() < deadline:
            try:
                series, units = read_series(path)
                profiles = read_profiles(path)
            except OSError:
                if not counts:
                    continue  # the file's very first bytes may not be there yet
                raise
            if series:
                n = len(series["step"])
                assert len(series["mean_velocity"]) == n  # cut to the rows every series has
                assert np.array_equal(series["step"], np.arange(n))
                assert units["step"] == "1"
                assert len(profiles.get("velocity", [])) == len(profiles.get("step", []))
                counts.append(n)
            time.sleep(0.01)
    finally:
        writer.wait(timeout=30)
    assert writer.returncode == 0
    assert len(counts) >= 5 and counts == sorted(counts) and counts[-1] > counts[0]
    series, _ = read_series(path)
    assert len(series["step"]) == rows


def test_compare_reports_missing_and_reshaped(tmp_path: Path) -> None:
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    with h5py.File(a, "w") as f:
        f["series/step"] = np.arange(4)
        f["series/Re_c"] = np.zeros(4)
        f["profiles/velocity"] = np.zeros((2, 3))
    with h5py.File(b, "w") as f:
        f["series/step"] = np.arange(4)
        f["series/max_mach"] = np.zeros(4)
        f["profiles/velocity"] = np.zeros((2, 4))
    diffs = {d.name: d.reason for d in compare_results(a, b)}
    assert diffs == {
        "series/Re_c": "only in the first file",
        "series/max_mach": "only in the second file",
        "profiles/velocity": "shape (2, 3) != (2, 4)",
    }
    with h5py.File(b, "a") as f:
        f["series/nan"] = np.array([np.nan, 1.0, 2.0, 3.0])
    with h5py.File(a, "a") as f:
        f["series/nan"] = np.array([np.nan, 1.0, 2.0, 3.0])
    assert "series/nan" not in {d.name for d in compare_results(a, b)}  # NaN equals NaN


def test_a_job_that_keeps_losing_its_worker_fails_with_the_reason(tmp_path: Path) -> None:
    from lbdem.config import settings
    from lbdem.schema import Attempt
    from lbdem.worker import tasks

    store = JobStore(tmp_path)
    job_id = store.new_id()
    lost = record(job_id, 1)
    lost.status = "running"
    lost.attempts = [
        Attempt(attempt=i + 1, worker="w", pid=1, started_at=datetime.now(UTC))
        for i in range(settings.max_attempts)
    ]
    store.create(lost, {})
    with pytest.raises(tasks._Skip, match="failed"):
        tasks._begin(store, job_id, "w")
    job = store.get(job_id)
    assert job is not None and job.status == "failed"
    assert job.message == f"gave up: the job lost its worker {settings.max_attempts} times"
    assert [a.outcome for a in job.attempts] == ["worker lost"] * settings.max_attempts


def test_schema_takes_every_section_the_solver_reads() -> None:
    wave = tiny_case(walls={"type": "none"})
    wave["fluid"]["initial"] = {"type": "shear_wave", "amplitude": 1e-3, "wavenumber": 2}
    assert validate_case(wave).fluid is not None
    dry = tiny_case()
    del dry["fluid"]
    dry["particles"] = {"density": 2500.0, "positions": [1e-6, 2e-6, 0.8e-6, 0.5e-6]}
    dry["dem"] = {"dt": 1e-9, "substeps": "auto"}
    dry["stability"] = {"max_overlap": 0.05, "max_dem_dt_ratio": 0.2}
    assert validate_case(dry).particles is not None
    with pytest.raises(CaseError, match="Input should be 'rest' or 'shear_wave'"):
        validate_case(tiny_case(fluid={"initial": {"type": "vortex"}}))


def test_next_attempt_ends_the_tree_a_lost_attempt_left(tmp_path: Path) -> None:
    from lbdem.schema import Attempt
    from lbdem.solver import Run, session_members
    from lbdem.worker import tasks

    # A process tree in its own session, as a solver run leaves it when its worker dies: a
    # parent that ignores SIGTERM and a child.
    tree = (
        "import signal, subprocess, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
        "subprocess.Popen(['sleep', '60']); time.sleep(60)"
    )
    run = Run([sys.executable, "-c", tree], cwd=tmp_path, log_path=tmp_path / "solver.log")
    run.start()
    time.sleep(0.5)
    assert len(session_members(run.pid)) == 2
    store = JobStore(tmp_path)
    job_id = store.new_id()
    lost = record(job_id, 1)
    lost.status, lost.solver_pid, lost.solver_create_time = "running", run.pid, run.create_time
    lost.attempts = [Attempt(attempt=1, worker="w", pid=1, started_at=datetime.now(UTC))]
    store.create(lost, {})
    begun = tasks._begin(store, job_id, "w2")
    assert session_members(run.pid) == []  # SIGTERM ignored: SIGKILL after the grace period
    assert run.wait() == -9
    assert [a.outcome for a in begun.attempts] == ["worker lost", None]
    assert begun.status == "running" and begun.solver_pid is None
    log = (store.folder(job_id) / "solver.log").read_text()
    assert "ended the solver left by a lost attempt: True" in log


@pytest.mark.parametrize(
    ("slurm_state", "ours", "status", "message", "again"),
    [
        (
            "TIMEOUT",
            False,
            "stopped",
            "Slurm job 7 reached its time limit (TIMEOUT, --time=00:03:00)",
            False,
        ),
        (
            "CANCELLED",
            False,
            "stopped",
            "Slurm job 7 was cancelled outside the service (CANCELLED)",
            False,
        ),
        ("CANCELLED", True, None, None, False),
        ("OUT_OF_MEMORY", False, "failed", "Slurm job 7 ran out of memory (OUT_OF_MEMORY)", False),
        ("PREEMPTED", False, None, "Slurm job 7 ended by Slurm (PREEMPTED)", True),
        ("NODE_FAIL", False, None, "Slurm job 7 ended by Slurm (NODE_FAIL)", True),
        ("COMPLETED", False, None, None, False),
        ("FAILED", False, None, None, False),
    ],
)
def test_slurm_end_states_map_to_job_states(
    slurm_state: str, ours: bool, status: str | None, message: str | None, again: bool
) -> None:
    from lbdem.config import Settings
    from lbdem.launchers import Handle, LaunchSpec, SlurmLauncher, parse_squeue_line

    launcher = SlurmLauncher(Settings(launcher="slurm"))
    # squeue -O's line for the job: exit_code is the batch script's raw wait status (4 << 8).
    details = parse_squeue_line(f"7|{slurm_state}|00:03:00|1024|None|")
    launcher._details = lambda _id: details  # type: ignore[method-assign]
    spec = LaunchSpec("a" * 32, Path("/nonexistent"), 2, "case.yaml", "result.h5", Path("log"), 130)
    handle = Handle("7", state={"limit": spec, "ending": ours})
    ended = launcher.wait(handle)
    code = None if again else 4  # srun may exit 0 after a node failure: no code then
    assert (ended.code, ended.status, ended.message, ended.again) == (code, status, message, again)


def test_slurm_batch_job_carries_ranks_folder_and_time() -> None:
    from lbdem.config import Settings
    from lbdem.launchers import LaunchSpec, SlurmLauncher, batch_script, time_minutes

    s = Settings(
        launcher="slurm",
        slurm_partition="long",
        slurm_account="proj42",
        slurm_sbatch_args="--qos=big --mem-per-cpu=2G",
        slurm_mpi="pmix",
    )
    spec = LaunchSpec(
        "b" * 32,
        Path("/data/jobs/x"),
        8,
        "case.yaml",
        "result.h5",
        Path("/data/jobs/x/solver.log"),
        86_400 + 60,
        "result.h5.checkpoint.h5",
    )
    launcher = SlurmLauncher(s)
    cmd = launcher.sbatch_command(spec)
    assert cmd[:2] == ["sbatch", "--parsable"]
    assert "--ntasks=8" in cmd and "--chdir=/data/jobs/x" in cmd
    assert f"--job-name=lbdem-{'b' * 32}" in cmd and "--no-requeue" in cmd
    assert "--time=1441" in cmd and time_minutes(30) == 1 and time_minutes(60) == 1
    assert cmd[-5:] == [
        "--partition=long",
        "--account=proj42",
        "--qos=big",
        "--mem-per-cpu=2G",
        "/data/jobs/x/attempt.sbatch",
    ]
    line = launcher.run_line(spec)
    assert line[:2] == ["srun", "--mpi=pmix"]
    assert line[-4:] == ["-output", "result.h5", "-restart", "result.h5.checkpoint.h5"]
    script = batch_script(line, spec.job_id)
    assert script.startswith("#!/bin/bash\n") and "trap " in script and 'exit "$code"' in script
    mpirun = SlurmLauncher(Settings(launcher="slurm", slurm_mpi="mpirun", mpirun_args=""))
    assert mpirun.run_line(spec)[:3] == ["mpirun", "-n", "8"]


def test_batch_script_keeps_the_solvers_exit_code_when_slurm_signals_everything(
    tmp_path: Path,
) -> None:
    """At its time limit Slurm sends SIGTERM to the batch shell and to the run at once; the run
    (here a stand-in that exits 4 on SIGTERM, as the solver does after its checkpoint) must
    decide the script's exit code, at any moment the signal arrives."""
    import os
    import signal

    from lbdem.launchers import batch_script

    solver = ["bash", "-c", 'trap "exit 4" TERM; while :; do sleep 0.01; done']
    script = tmp_path / "attempt.sbatch"
    script.write_text(batch_script(solver, "c" * 32))
    for delay in [0.02 * (k % 10 + 1) for k in range(40)]:
        proc = subprocess.Popen(
            ["bash", str(script)], stdout=subprocess.PIPE, text=True, start_new_session=True
        )
        time.sleep(delay)
        os.killpg(proc.pid, signal.SIGTERM)  # the whole job, as slurmstepd does
        out, _ = proc.communicate(timeout=10)
        assert (proc.returncode, out.splitlines()[-1]) == (4, "# exit 4"), out


def test_a_time_limit_keeps_the_solvers_stop_when_srun_ends_on_the_sigterm() -> None:
    """srun is in the batch step, which Slurm signals at the time limit too: its 143 (or -15 from
    Slurm's record) gives way to the solver's own end event, "stopped" (exit 4); without that
    event, or for any other end, the code stands."""
    from lbdem.launchers import timeout_exit_code

    assert timeout_exit_code(143, "TIMEOUT", "stopped") == 4
    assert timeout_exit_code(-15, "TIMEOUT", "stopped") == 4
    assert timeout_exit_code(143, "TIMEOUT", None) == 143  # the solver never said it stopped
    assert timeout_exit_code(143, "TIMEOUT", "unstable") == 143
    assert timeout_exit_code(143, "CANCELLED", "stopped") == 143  # not the time limit
    assert timeout_exit_code(137, "TIMEOUT", "stopped") == 137  # SIGKILL: no clean stop
    assert timeout_exit_code(4, "TIMEOUT", "stopped") == 4
    assert timeout_exit_code(None, "TIMEOUT", None) is None


def test_the_results_status_witnesses_the_stop_when_the_end_line_is_lost(tmp_path: Path) -> None:
    """Where the solver's end line never reached the log, the result's own status (written before
    that line) says whether it stopped cleanly: "stopped" maps srun's 143 to 4; "running" (a run
    killed before it could finish) and a missing file leave the code as it is."""
    from lbdem.launchers import LaunchSpec, _result_status, timeout_exit_code

    spec = LaunchSpec("j", tmp_path, 1, "case.yaml", "result.h5", tmp_path / "log", 60.0)
    assert _result_status(spec) is None
    for status, code in (("stopped", 4), ("running", 143)):
        with h5py.File(tmp_path / "result.h5", "w") as f:
            f.attrs["status"] = status
        assert _result_status(spec) == status
        assert timeout_exit_code(143, "TIMEOUT", _result_status(spec)) == code


def test_squeue_lines_as_slurm_22_05_prints_them() -> None:
    """Lines of ``squeue --noheader -O JobID:|,State:|,TimeLimit:|,exit_code:|,Reason:|`` from
    Debian 12's Slurm 22.05.8, each checked against ``scontrol show job`` of the same job."""
    from lbdem.launchers import SlurmJob, parse_squeue_line

    # "exit 3" (scontrol: ExitCode=3:0), and a batch shell killed by SIGKILL (ExitCode=0:9).
    assert parse_squeue_line("1|FAILED|2:00|768|NonZeroExitCode|") == SlurmJob(
        "1", "FAILED", "2:00", 3, "NonZeroExitCode"
    )
    assert parse_squeue_line("3|FAILED|365-00:00:00|9|JobLaunchFailure|\n").exit_code == -9
    assert parse_squeue_line("4|RUNNING|UNLIMITED|0|None|").exit_code == 0
    # A pending job's reason may hold spaces and brackets; sacct's "code:signal" reads too.
    pending = parse_squeue_line("5|PENDING|10:00||(ReqNodeNotAvail, Reserved for maintenance)|")
    assert pending.exit_code is None
    assert pending.reason == "(ReqNodeNotAvail, Reserved for maintenance)"
    assert parse_squeue_line("6|CANCELLED|1:00|0:15|None|").exit_code == -15


def fake_slurm(folder: Path, sbatch_says: list[tuple[int, str]], listed: str = "") -> Path:
    """sbatch and squeue stand-ins in folder: the n-th sbatch call answers sbatch_says[n] (its
    exit code and its output), the last one from then on; squeue prints ``listed``."""
    folder.mkdir(exist_ok=True)
    answers = folder / "answers"
    answers.write_text("\n".join(f"{code} {text}" for code, text in sbatch_says) + "\n")
    (folder / "sbatch").write_text(
        "#!/bin/bash\n"
        f'echo "$@" >> {folder}/sbatch.calls\n'
        f"n=$(wc -l < {folder}/sbatch.calls)\n"
        f'line=$(sed -n "${{n}}p" {answers}); [ -n "$line" ] || line=$(tail -n1 {answers})\n'
        "code=${line%% *}; text=${line#* }\n"
        'if [ "$code" = 0 ]; then echo "$text"; else echo "sbatch: error: $text" >&2; fi\n'
        'exit "$code"\n'
    )
    (folder / "squeue").write_text(f"#!/bin/bash\nprintf '%s' {listed!r}\n")
    for name in ("sbatch", "squeue"):
        (folder / name).chmod(0o755)
    return folder


def submitting(tmp_path: Path, sbatch_says: list[tuple[int, str]], listed: str = "") -> Any:
    from lbdem.config import Settings
    from lbdem.launchers import LaunchSpec, SlurmLauncher

    bin_dir = fake_slurm(tmp_path / "bin", sbatch_says, listed)
    launcher = SlurmLauncher(Settings(launcher="slurm", slurm_bin_dir=str(bin_dir)))
    waits: list[float] = []
    launcher.retry_sleep = waits.append
    spec = LaunchSpec("d" * 32, tmp_path, 1, "case.yaml", "result.h5", tmp_path / "solver.log", 60)
    calls = bin_dir / "sbatch.calls"
    return launcher, spec, waits, lambda: len(calls.read_text().splitlines())


BUSY = "Batch job submission failed: Unable to contact slurm controller (connect failure)"


def test_sbatch_is_tried_again_while_slurm_is_busy(tmp_path: Path) -> None:
    launcher, spec, waits, calls = submitting(
        tmp_path, [(1, BUSY), (1, BUSY), (1, "Socket timed out on send/recv operation"), (0, "42")]
    )
    assert launcher.submit(launcher.sbatch_command(spec), spec) == "42"
    assert calls() == 4 and waits == [1, 2, 4]  # 1 s, then twice as long each time
    notes = [x for x in spec.log_path.read_text().splitlines() if "trying again" in x]
    assert len(notes) == 3 and "Unable to contact slurm controller" in notes[0]
    assert notes[2].endswith("trying again in 4 s (try 3)")


def test_sbatch_refused_for_good_fails_at_once(tmp_path: Path) -> None:
    from lbdem.launchers import LaunchError

    refusal = "Batch job submission failed: Invalid account or account/partition combination"
    launcher, spec, waits, calls = submitting(tmp_path, [(1, refusal)])
    with pytest.raises(LaunchError, match="sbatch exited 1: sbatch: error: .*Invalid account"):
        launcher.submit(launcher.sbatch_command(spec), spec)
    assert calls() == 1 and waits == []


def test_sbatch_gives_up_after_its_patience_with_slurms_last_answer(tmp_path: Path) -> None:
    from lbdem.launchers import LaunchError

    launcher, spec, waits, calls = submitting(tmp_path, [(1, BUSY)])
    launcher.retry_sleep = time.sleep  # the patience is wall-clock time
    launcher.submit_patience = 2.0
    t0 = time.monotonic()
    with pytest.raises(LaunchError) as err:
        launcher.submit(launcher.sbatch_command(spec), spec)
    # Tries at 0, 1 and 3 s: the third ends past the patience of 2 s.
    assert 3.0 <= time.monotonic() - t0 < 10 and calls() == 3
    assert str(err.value).startswith(f"sbatch exited 1: sbatch: error: {BUSY}")
    assert str(err.value).endswith("(Slurm answered busy to 3 tries over 3 s)")


def test_a_submission_slurm_took_without_answering_is_not_made_twice(tmp_path: Path) -> None:
    # The controller took the job but its answer timed out; squeue then lists it by its name.
    listed = "77|PENDING|2:00||Priority|\n"
    launcher, spec, waits, calls = submitting(
        tmp_path,
        [(1, "Batch job submission failed: Socket timed out on send/recv operation")],
        listed,
    )
    assert launcher.submit(launcher.sbatch_command(spec), spec) == "77"
    assert calls() == 1 and waits == [1]
    assert "sbatch: Slurm had taken the job: 77" in spec.log_path.read_text()


def test_a_lost_attempts_tree_is_told_from_a_reused_pid(tmp_path: Path) -> None:
    """end_lost ends a session only when its leader is the process that was recorded: by
    psutil's create time, or by the start in clock ticks that older records hold (read here
    from /proc/PID/stat, field 22, as those records were written)."""
    from lbdem.config import Settings
    from lbdem.launchers import LocalLauncher
    from lbdem.solver import Run, session_members

    run = Run(["sleep", "60"], cwd=tmp_path, log_path=tmp_path / "solver.log")
    run.start()
    try:
        launcher = LocalLauncher(Settings(cancel_grace=1))
        assert run.create_time is not None
        for other in (run.create_time - 5, run.create_time + 5, None):
            assert launcher.end_lost(str(run.pid), "e" * 32, {"create_time": other}) is None
        assert session_members(run.pid) == [run.pid]  # a different process: left alone
        stat = Path(f"/proc/{run.pid}/stat").read_text()
        ticks = int(stat[stat.rindex(")") + 2 :].split()[19])
        said = launcher.end_lost(str(run.pid), "e" * 32, {"start_ticks": ticks})
        assert said == "ended the solver left by a lost attempt: True"
        assert run.wait() == -15 and session_members(run.pid) == []
    finally:
        if run.proc is not None and run.proc.poll() is None:
            run.proc.kill()
            run.wait()


def test_the_lease_is_one_workers_until_it_lapses(redis_server: Any) -> None:
    """The worker's lease (a redis-py Lock): one holder at a time, renewed to its full period
    while ours, lost once it lapsed and another took it; giving it back never frees another's."""
    from lbdem.config import settings
    from lbdem.jobs import Coordination, renew

    coord = Coordination(settings.redis_url)
    job = "f" * 32
    mine, theirs = coord.lease(job, 0.5), coord.lease(job, 0.5)
    assert mine.acquire(blocking=False, token="w1:1:aa")
    assert not theirs.acquire(blocking=False, token="w2:2:bb")
    assert coord.holder(job) == "w1:1:aa"
    redis_server.pexpire(f"lbdem:lease:{job}", 100)
    assert renew(mine) and redis_server.pttl(f"lbdem:lease:{job}") > 400  # back to 0.5 s
    wait_until(lambda: coord.holder(job) is None, 5, 0.02, what="the lease to lapse")
    assert theirs.acquire(blocking=False, token="w2:2:bb")
    assert not renew(mine)  # lost: another worker holds it now
    with pytest.raises(LockError):
        mine.release()
    assert coord.holder(job) == "w2:2:bb"
    theirs.release()
    assert coord.holder(job) is None
