"""Launchers: how a worker starts one attempt of a job, follows it, signals it and ends it.

The run task talks to one interface; ``LBDEM_LAUNCHER`` chooses the implementation:

- ``local``: ``mpirun -n R lbdem ...`` on the worker's own host, in a session of its own
  (what the service always did); the worker pipes the output into the job's ``solver.log``.
- ``slurm``: each attempt is a batch job (``sbatch``; ``srun lbdem ...`` inside) running in the
  job's folder, which must be on a file system the worker and the compute nodes share. Slurm
  writes the output to ``solver.log``; the worker reads the progress lines from that file and
  follows the job's state through ``squeue`` (``scontrol``/``sacct`` once it has ended), and
  ends it with ``scancel``. The Slurm job id is the attempt's launcher id, so any worker on any
  host can end an attempt whose worker was lost.
"""

from __future__ import annotations

import math
import os
import re
import shlex
import signal
import subprocess
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from tenacity import (
    RetryCallState,
    Retrying,
    retry_if_exception_type,
    stop_after_delay,
    wait_exponential,
)

from .config import Settings
from .solver import (
    EXIT_MEANING,
    EXIT_STOPPED,
    Run,
    create_time,
    end_session,
    parse_event,
    run_command,
    same_start,
    signal_tree,
    solver_env,
    solver_path,
    ticks_to_time,
    tree,
)


class LaunchError(RuntimeError):
    """The launcher could not start the attempt (nothing runs)."""


class SlurmBusy(LaunchError):
    """Slurm did not answer a submission: its controller is busy, restarting or unreachable."""


@dataclass
class LaunchSpec:
    """One attempt of a job: what to run, where, and for how long at most."""

    job_id: str
    folder: Path
    ranks: int
    case: str
    output: str
    log_path: Path
    #: Seconds the run may take before it is stopped (the case's wall time plus slack).
    time_limit: float
    restart: str | None = None
    #: A fork's attempt: the restart may change the gradient, friction, restitution (-fork).
    fork: bool = False


@dataclass
class Ended:
    """How an attempt ended, as far as the launcher knows.

    ``code`` is the solver's exit code (negative: killed by that signal; None: unknown).
    ``status``/``message`` are set when the launcher itself knows better than the code (a
    Slurm TIMEOUT, an out-of-memory kill); ``again`` when the attempt was lost through no
    fault of the job (a preempted job, a failed node) and should run again from its
    checkpoint.
    """

    code: int | None
    status: str | None = None
    message: str | None = None
    again: bool = False


@dataclass
class Handle:
    """A started attempt: its launcher id (the mpirun pid, the Slurm job id)."""

    launcher_id: str
    pid: int | None = None
    #: When the mpirun process started (psutil's create_time), to tell it from a reused pid.
    create_time: float | None = None
    state: dict[str, Any] = field(default_factory=dict)


class Launcher(ABC):
    """Start, follow, signal and end one attempt; end what a lost attempt left."""

    name: str
    #: True when the launcher enforces the attempt's time limit itself (Slurm's --time).
    enforces_time_limit: bool = False

    def __init__(self, settings: Settings) -> None:
        self.settings = settings

    @abstractmethod
    def start(self, spec: LaunchSpec) -> Handle:
        """Start the attempt; LaunchError when it could not be started."""

    @abstractmethod
    def follow(self, handle: Handle) -> Iterator[dict[str, Any]]:
        """The solver's progress events until the attempt has ended."""

    @abstractmethod
    def wait(self, handle: Handle) -> Ended:
        """The end of an attempt whose output has ended."""

    @abstractmethod
    def signal(self, handle: Handle, sig: int) -> None:
        """Send a signal to every solver process of the attempt."""

    @abstractmethod
    def end(self, handle: Handle, grace: float) -> bool:
        """SIGTERM, then SIGKILL after ``grace``; True when nothing of the attempt is left."""

    @abstractmethod
    def end_lost(self, launcher_id: str | None, job_id: str, extra: dict[str, Any]) -> str | None:
        """End what an attempt whose worker was lost left running; a line for the log, or None
        when nothing was left."""


class LocalLauncher(Launcher):
    """``mpirun`` on this host, in a session of its own (the whole tree ends together)."""

    name = "local"

    def start(self, spec: LaunchSpec) -> Handle:
        run = Run(
            run_command(self.settings, spec.ranks, spec.case, spec.output, spec.restart, spec.fork),
            cwd=spec.folder,
            log_path=spec.log_path,
        )
        try:
            run.start()
        except OSError as exc:
            raise LaunchError(f"could not start mpirun: {exc}") from exc
        return Handle(str(run.pid), pid=run.pid, create_time=run.create_time, state={"run": run})

    def follow(self, handle: Handle) -> Iterator[dict[str, Any]]:
        run: Run = handle.state["run"]
        yield from run.events()

    def wait(self, handle: Handle) -> Ended:
        run: Run = handle.state["run"]
        return Ended(run.wait())

    def signal(self, handle: Handle, sig: int) -> None:
        signal_tree(int(handle.launcher_id), sig)

    def end(self, handle: Handle, grace: float) -> bool:
        run: Run = handle.state["run"]
        if run.proc is None:
            return True
        return end_session(run.pid, grace)

    def end_lost(self, launcher_id: str | None, job_id: str, extra: dict[str, Any]) -> str | None:
        if launcher_id is None:
            return None
        sid = int(launcher_id)
        started = extra.get("create_time")
        if started is None and extra.get("start_ticks") is not None:  # a record before psutil
            started = ticks_to_time(int(extra["start_ticks"]))
        # A live leader with another start time is a new process that reuses the pid; with
        # the leader gone, its session id is not reused while any process is left in it.
        leader = create_time(sid)
        if (leader is None or same_start(leader, started)) and tree(sid):
            gone = end_session(sid, self.settings.cancel_grace)
            return f"ended the solver left by a lost attempt: {gone}"
        return None


# Slurm.

#: States of a Slurm job that has not ended (squeue's long names).
SLURM_LIVE = frozenset(
    {
        "PENDING",
        "CONFIGURING",
        "RUNNING",
        "COMPLETING",
        "SUSPENDED",
        "STOPPED",
        "SIGNALING",
        "STAGE_OUT",
        "RESIZING",
        "REQUEUED",
        "REQUEUE_FED",
        "REQUEUE_HOLD",
        "RESV_DEL_HOLD",
        "SPECIAL_EXIT",
    }
)
#: What sbatch says when Slurm did not take the submission for a while, not for good
#: (slurm_errno.c's messages for a controller that is busy, restarting or unreachable;
#: sbatch prints "sbatch: error: Batch job submission failed: <message>" and exits 1).
SLURM_BUSY = (
    "Unable to contact slurm controller",  # connect, send, receive or shutdown failure
    "Socket timed out on send/recv operation",
    "Zero Bytes were transmitted or received",
    "Communication connection failure",
    "Message send failure",
    "Message receive failure",
    "Unable to create job record, try again",
    "Slurm backup controller in standby mode",
    "Slurm temporarily unable to accept job",
    "Resource temporarily unavailable",
    "Rate limit exceeded",
)

#: squeue's fields for one job, each ended by "|" (``-O name:|``: neither padded nor cut).
#: Not ``squeue --json``: Debian 12's Slurm (22.05) has it, but ignores -j, -n and --states
#: with it and lists every job of the cluster (seen with 22.05.8), every user's at each poll.
SQUEUE_FORMAT = "JobID:|,State:|,TimeLimit:|,exit_code:|,Reason:|"


@dataclass
class SlurmJob:
    """One job as squeue shows it."""

    slurm_id: str
    #: The long state name (RUNNING, TIMEOUT, ...).
    state: str
    #: As Slurm prints it ("3:00", "1-00:00:00").
    time_limit: str
    #: The batch script's exit code, negative for the signal that ended it; None when unknown.
    exit_code: int | None
    reason: str


def parse_squeue_line(line: str) -> SlurmJob:
    """A line of ``squeue -O SQUEUE_FORMAT`` (the reason, last, may hold anything)."""
    slurm_id, state, limit, code, reason = line.rstrip("\n").split("|", 4)
    reason = reason.removesuffix("|").strip()
    return SlurmJob(slurm_id.strip(), state.strip(), limit.strip(), _exit_code(code), reason)


def _exit_code(text: str) -> int | None:
    """squeue's exit_code: the raw wait status in 22.05 (768 for exit 3, 9 for SIGKILL), or
    "code:signal" as sacct and scontrol write it; negative for a signal."""
    text = text.strip()
    if ":" in text:
        code, sig = (int(x) for x in text.split(":")[:2])
        return -sig if sig else code
    return os.waitstatus_to_exitcode(int(text)) if text.isdigit() else None


def _log_line(path: Path, line: str) -> None:
    with open(path, "a") as f:
        f.write(f"# {time.strftime('%Y-%m-%dT%H:%M:%S%z')} {line}\n")


_EXIT_LINE = re.compile(r"^# exit (-?\d+)\s*$")
_SCRIPT = "attempt.sbatch"


def _job_name(job_id: str) -> str:
    return f"lbdem-{job_id}"


def time_minutes(seconds: float) -> int:
    """Slurm's --time in whole minutes (its granularity), rounded up, at least 1."""
    return max(1, math.ceil(seconds / 60.0))


def batch_script(run: list[str], job_id: str) -> str:
    """The batch script of one attempt: the run in the foreground, its exit code kept.

    Slurm signals the batch shell too when it ends a job at its time limit. A trapped signal
    waits until the foreground command ends (bash's rule), so the shell outlives the solver,
    which checkpoints and exits 4, and that exit code reaches the log and the job's own.
    (A run in the background with ``wait`` loses the code: bash's ``wait`` cut short by the
    trap may return 127 or -1 for a child that ended at the same moment.)
    """
    line = " ".join(shlex.quote(a) for a in run)
    return (
        "#!/bin/bash\n"
        f"# lbdem job {job_id}: one attempt, written by the service; sbatch runs it in the"
        " job's folder.\n"
        "trap 'echo \"# batch script: SIGTERM\"' TERM\n"
        "export HDF5_USE_FILE_LOCKING=FALSE\n"
        f"echo {shlex.quote('$ ' + line)}\n"
        f"{line}\n"
        "code=$?\n"
        'echo "# exit $code"\n'
        'exit "$code"\n'
    )


def timeout_exit_code(code: int | None, state: str, solver_end: str | None) -> int | None:
    """The attempt's exit code once Slurm has ended it.

    At the time limit Slurm sends SIGTERM to every step of the job: the solver's, which
    checkpoints and exits 4, and the batch step, where srun itself may end on it first and
    report 143 (128 + SIGTERM) whatever its tasks did. The solver's own last line, its end
    event with status "stopped", then says what the attempt's code was.
    """
    signalled = code in (128 + signal.SIGTERM, -signal.SIGTERM)
    if state == "TIMEOUT" and signalled and solver_end == EXIT_MEANING[EXIT_STOPPED]:
        return EXIT_STOPPED
    return code


def _result_status(spec: LaunchSpec) -> str | None:
    """The status the solver wrote into the result before its end line ("stopped" once it has
    checkpointed on a signal): the second witness where that line did not reach the log (srun,
    signalled at the time limit itself, may end before it forwards the tasks' last output)."""
    from .results import read_status

    try:
        return read_status(spec.folder / spec.output)[0] or None
    except (OSError, KeyError, LookupError):
        return None


def _run_tool(cmd: list[str], timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL, check=False
    )


@lru_cache(maxsize=4)
def srun_has_pmix(srun: str) -> bool:
    """Whether this Slurm's srun offers --mpi=pmix (``srun --mpi=list``)."""
    try:
        out = _run_tool([srun, "--mpi=list"], timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return bool(re.search(r"\bpmix\b", out.stdout + out.stderr))


class SlurmLauncher(Launcher):
    """Each attempt one batch job: ``sbatch``, followed by ``squeue``, ended by ``scancel``."""

    name = "slurm"
    enforces_time_limit = True

    def __init__(self, settings: Settings) -> None:
        super().__init__(settings)
        #: Seconds sbatch is tried again while Slurm answers busy (a restart of slurmctld,
        #: or a backup controller taking over, takes a minute or two).
        self.submit_patience = settings.slurm_submit_patience
        #: How the launcher waits between tries (tests count the waits instead).
        self.retry_sleep: Callable[[float], None] = time.sleep

    def _tool(self, name: str) -> str:
        folder = self.settings.slurm_bin_dir
        return str(Path(folder) / name) if folder else name

    def run_line(self, spec: LaunchSpec) -> list[str]:
        """What the batch script runs: ``srun --mpi=pmix lbdem ...``, or mpirun without pmix."""
        s = self.settings
        solver = [str(solver_path(s)), spec.case, "-output", spec.output]
        if spec.restart is not None:
            solver += ["-restart", spec.restart, *(["-fork"] if spec.fork else [])]
        mpi = s.slurm_mpi
        if mpi == "auto":
            mpi = "pmix" if srun_has_pmix(self._tool("srun")) else "mpirun"
        if mpi == "mpirun":  # Open MPI reads the allocation itself
            return [s.mpirun, *s.mpirun_extra_args, "-n", str(spec.ranks), *solver]
        srun = [self._tool("srun"), f"--mpi={mpi}", *shlex.split(s.slurm_srun_args)]
        return [*srun, *solver]

    def sbatch_command(self, spec: LaunchSpec) -> list[str]:
        s = self.settings
        cmd = [
            self._tool("sbatch"),
            "--parsable",
            f"--job-name={_job_name(spec.job_id)}",
            f"--ntasks={spec.ranks}",
            f"--chdir={spec.folder}",
            f"--output={spec.log_path}",
            "--open-mode=append",
            f"--time={time_minutes(spec.time_limit)}",
            "--no-requeue",  # the service, not Slurm, decides when an attempt runs again
        ]
        if s.slurm_partition:
            cmd.append(f"--partition={s.slurm_partition}")
        if s.slurm_account:
            cmd.append(f"--account={s.slurm_account}")
        cmd += shlex.split(s.slurm_sbatch_args)
        return [*cmd, str(spec.folder / _SCRIPT)]

    def start(self, spec: LaunchSpec) -> Handle:
        script = spec.folder / _SCRIPT
        script.write_text(batch_script(self.run_line(spec), spec.job_id))
        script.chmod(0o755)
        cmd = self.sbatch_command(spec)
        with open(spec.log_path, "a") as log:
            if self.settings.slurm_mpi == "auto" and not srun_has_pmix(self._tool("srun")):
                log.write("# srun offers no --mpi=pmix here: the batch job runs mpirun\n")
            log.write("$ " + " ".join(cmd) + "\n")
            offset = log.tell()
        slurm_id = self.submit(cmd, spec)
        return Handle(slurm_id, state={"log": spec.log_path, "offset": offset, "limit": spec})

    def submit(self, cmd: list[str], spec: LaunchSpec) -> str:
        """Run sbatch; the Slurm job id.

        While Slurm answers busy (:data:`SLURM_BUSY`) sbatch is tried again, 1 s after the
        first failure and twice as long after each next one (at most 30 s between tries),
        for ``submit_patience`` seconds; then the attempt fails with Slurm's last answer.
        Any other refusal fails it at once. A submission that timed out may have been
        accepted all the same (Slurm's reply was lost, not the job): before each new try
        the job is looked for by its name, and taken when it is there.
        """

        def note(state: RetryCallState) -> None:
            error = state.outcome.exception() if state.outcome else None
            wait = state.next_action.sleep if state.next_action else 0.0
            _log_line(
                spec.log_path,
                f"sbatch: Slurm is busy ({error}); trying again in {wait:.0f} s"
                f" (try {state.attempt_number})",
            )

        retrying = Retrying(
            retry=retry_if_exception_type(SlurmBusy),
            stop=stop_after_delay(self.submit_patience),
            wait=wait_exponential(multiplier=1, min=1, max=30),
            sleep=self.retry_sleep,
            before_sleep=note,
            reraise=True,
        )
        started = time.monotonic()
        tries = 0

        def once() -> str:
            nonlocal tries
            tries += 1
            return self._submit_once(cmd, spec, again=tries > 1)

        try:
            return retrying(once)
        except SlurmBusy as exc:
            raise LaunchError(
                f"{exc} (Slurm answered busy to {tries} tries over"
                f" {time.monotonic() - started:.0f} s)"
            ) from exc

    def _submit_once(self, cmd: list[str], spec: LaunchSpec, again: bool) -> str:
        found = self.ids_named(_job_name(spec.job_id)) if again else []
        if found:  # an earlier try's submission that Slurm took without answering
            _log_line(spec.log_path, f"sbatch: Slurm had taken the job: {found[-1]}")
            return found[-1]
        try:
            out = _run_tool(cmd, timeout=60)
        except subprocess.TimeoutExpired as exc:
            raise SlurmBusy(f"sbatch did not answer in {exc.timeout:g} s") from exc
        except OSError as exc:
            raise LaunchError(f"could not run sbatch: {exc}") from exc
        if out.returncode != 0:
            said = out.stderr.strip()[-500:]
            busy = SlurmBusy if any(m in said for m in SLURM_BUSY) else LaunchError
            raise busy(f"sbatch exited {out.returncode}: {said}")
        # --parsable: "jobid" or "jobid;cluster".
        slurm_id = out.stdout.strip().split(";")[0]
        if not slurm_id.isdigit():
            raise LaunchError(f"sbatch answered no job id: {out.stdout.strip()[-200:]!r}")
        return slurm_id

    # What Slurm says about a job.

    def jobs(self, *select: str) -> list[SlurmJob] | None:
        """``squeue`` for the jobs that ``select`` picks (``-j ID``, ``-n NAME``); None when
        squeue failed (it fails for a job id it no longer knows)."""
        try:
            out = _run_tool([self._tool("squeue"), "--noheader", *select, "-O", SQUEUE_FORMAT])
        except (OSError, subprocess.TimeoutExpired):
            return None
        if out.returncode != 0:
            return None
        return [parse_squeue_line(line) for line in out.stdout.splitlines() if line.strip()]

    def ids_named(self, name: str) -> list[str]:
        """The live (pending or running) jobs of that name, oldest first."""
        found = self.jobs("--name", name) or []
        return sorted((j.slurm_id for j in found if j.state in SLURM_LIVE), key=int)

    def _job(self, slurm_id: str) -> SlurmJob | None:
        """What squeue says about one job, in any state (None once Slurm forgot it)."""
        listed = self.jobs("--states=all", "--jobs", slurm_id) or []
        return next((j for j in listed if j.slurm_id == slurm_id), None)

    def query(self, slurm_id: str) -> tuple[str, str]:
        """The job's state and reason (squeue while Slurm holds it, then sacct); ("", "")
        when neither knows it (yet)."""
        job = self._job(slurm_id)
        if job is not None:
            return job.state, job.reason
        return self._sacct(slurm_id)

    def _sacct(self, slurm_id: str) -> tuple[str, str]:
        # --parsable2 rather than --json: sacct's JSON layout differs between the Slurm
        # versions in use (22.05's v0.0.38 and later ones), and without an accounting database
        # (the tests' Slurm) there is nothing to check it against.
        cmd = [self._tool("sacct"), "--noheader", "--parsable2", "--allocations"]
        try:
            out = _run_tool([*cmd, "--jobs", slurm_id, "--format", "State,Reason"])
        except (OSError, subprocess.TimeoutExpired):
            return "", ""
        lines = [x for x in out.stdout.splitlines() if x.strip()]
        if out.returncode != 0 or not lines:
            return "", ""
        state, _, reason = lines[0].partition("|")
        # "CANCELLED by 1000": the state is the first word.
        return state.split()[0] if state.strip() else "", reason.strip()

    def _details(self, slurm_id: str) -> SlurmJob | None:
        """The job as Slurm holds it after its end (None once Slurm forgot it)."""
        return self._job(slurm_id)

    def live(self, slurm_id: str) -> bool:
        state, _ = self.query(slurm_id)
        return state in SLURM_LIVE

    def follow(self, handle: Handle) -> Iterator[dict[str, Any]]:
        log_path: Path = handle.state["log"]
        offset: int = handle.state["offset"]
        partial = ""
        unknown_since: float | None = None
        last_state = ""
        ended = False
        while True:
            state, reason = self.query(handle.launcher_id)
            if state and state != last_state and state == "PENDING":
                yield {"event": "waiting", "message": f"waiting in the Slurm queue ({reason})"}
            last_state = state or last_state
            if state and state not in SLURM_LIVE:
                ended = True
            elif not state:  # not known (yet, or any more): give Slurm a while
                unknown_since = unknown_since or time.monotonic()
                ended = time.monotonic() - unknown_since > 60
            try:
                with open(log_path, "rb") as f:
                    f.seek(offset)
                    data = f.read()
            except FileNotFoundError:
                data = b""
            offset += len(data)
            text = partial + data.decode(errors="replace")
            *lines, partial = text.split("\n")
            for line in lines:
                m = _EXIT_LINE.match(line)
                if m:
                    handle.state["code"] = int(m.group(1))
                event = parse_event(line)
                if event is not None:
                    if event.get("event") == "end":
                        handle.state["solver_end"] = event.get("status")
                    yield event
            if ended:
                handle.state["slurm_state"], handle.state["reason"] = state, reason
                return
            time.sleep(self.settings.slurm_poll_interval)

    def wait(self, handle: Handle) -> Ended:
        state = handle.state.get("slurm_state") or ""
        details = self._details(handle.launcher_id)
        if details is not None and details.state:
            state = details.state
        code = handle.state.get("code")  # the batch script's own "# exit N" line
        lost = state in ("PREEMPTED", "NODE_FAIL", "BOOT_FAIL")
        if code is None and not lost and details is not None:
            code = details.exit_code
        spec: LaunchSpec = handle.state["limit"]
        solver_end = handle.state.get("solver_end") or _result_status(spec)
        code = timeout_exit_code(code, state, solver_end)
        where = f"Slurm job {handle.launcher_id}"
        if state == "TIMEOUT":
            return Ended(
                code,
                "stopped",
                f"{where} reached its time limit (TIMEOUT, --time="
                f"{(details.time_limit if details else '') or time_minutes(spec.time_limit)})",
            )
        if state == "CANCELLED" and not handle.state.get("ending"):
            return Ended(code, "stopped", f"{where} was cancelled outside the service (CANCELLED)")
        if state == "OUT_OF_MEMORY":
            return Ended(code, "failed", f"{where} ran out of memory (OUT_OF_MEMORY)")
        if lost:  # srun itself may exit 0 after a node failure: the code means nothing
            return Ended(None, None, f"{where} ended by Slurm ({state})", again=True)
        if state in ("DEADLINE", "") and code is None:
            return Ended(code, "failed", f"{where} ended: {state or 'state unknown'}")
        return Ended(code)

    def signal(self, handle: Handle, sig: int) -> None:
        name = signal.Signals(sig).name.removeprefix("SIG")
        _run_tool([self._tool("scancel"), f"--signal={name}", handle.launcher_id])

    def _wait_ended(self, slurm_id: str, seconds: float) -> bool:
        deadline = time.monotonic() + seconds
        while True:
            if not self.live(slurm_id):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(min(0.25, self.settings.slurm_poll_interval))

    def end(self, handle: Handle, grace: float) -> bool:
        handle.state["ending"] = True
        return self._end_id(handle.launcher_id, grace)

    def _end_id(self, slurm_id: str, grace: float) -> bool:
        state, _ = self.query(slurm_id)
        if state not in SLURM_LIVE:
            return True
        scancel = self._tool("scancel")
        if state == "RUNNING":
            # SIGTERM to the solver's ranks only: it checkpoints and exits 4, the batch
            # script ends with that code.
            _run_tool([scancel, "--signal=TERM", slurm_id])
            if self._wait_ended(slurm_id, grace):
                return True
        # Slurm's own end: SIGTERM to everything, SIGKILL after its KillWait.
        _run_tool([scancel, slurm_id])
        return self._wait_ended(slurm_id, 120.0)

    def end_lost(self, launcher_id: str | None, job_id: str, extra: dict[str, Any]) -> str | None:
        ids = {launcher_id} if launcher_id else set()
        # An attempt whose worker died between sbatch and the record: found by its name.
        ids.update(self.ids_named(_job_name(job_id)))
        ended = []
        for slurm_id in sorted(ids):
            if self.live(slurm_id):
                ended.append(f"{slurm_id}: {self._end_id(slurm_id, self.settings.cancel_grace)}")
        if not ended:
            return None
        return "ended the Slurm job left by a lost attempt: " + ", ".join(ended)


def launcher_for(settings: Settings, name: str | None = None) -> Launcher:
    """The launcher of that name (an attempt's own), or the configured one."""
    kind = name or settings.launcher
    if kind == "slurm":
        return SlurmLauncher(settings)
    if kind == "local":
        return LocalLauncher(settings)
    raise ValueError(f"unknown launcher {kind!r}")


__all__ = [
    "Ended",
    "Handle",
    "LaunchError",
    "LaunchSpec",
    "Launcher",
    "LocalLauncher",
    "SlurmBusy",
    "SlurmJob",
    "SlurmLauncher",
    "batch_script",
    "launcher_for",
    "solver_env",
    "time_minutes",
]
