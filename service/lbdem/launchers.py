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
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from .config import Settings
from .solver import (
    EXIT_MEANING,
    EXIT_STOPPED,
    Run,
    end_session,
    parse_event,
    run_command,
    session_members,
    solver_env,
    solver_path,
    start_ticks,
)


class LaunchError(RuntimeError):
    """The launcher could not start the attempt (nothing runs)."""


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
    start_ticks: int | None = None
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
            run_command(self.settings, spec.ranks, spec.case, spec.output, spec.restart),
            cwd=spec.folder,
            log_path=spec.log_path,
        )
        try:
            run.start()
        except OSError as exc:
            raise LaunchError(f"could not start mpirun: {exc}") from exc
        return Handle(str(run.pid), pid=run.pid, start_ticks=run.start_ticks, state={"run": run})

    def follow(self, handle: Handle) -> Iterator[dict[str, Any]]:
        run: Run = handle.state["run"]
        yield from run.events()

    def wait(self, handle: Handle) -> Ended:
        run: Run = handle.state["run"]
        return Ended(run.wait())

    def signal(self, handle: Handle, sig: int) -> None:
        for pid in session_members(int(handle.launcher_id)):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass

    def end(self, handle: Handle, grace: float) -> bool:
        run: Run = handle.state["run"]
        if run.proc is None:
            return True
        return end_session(run.pid, grace, run.proc)

    def end_lost(self, launcher_id: str | None, job_id: str, extra: dict[str, Any]) -> str | None:
        if launcher_id is None:
            return None
        sid, ticks = int(launcher_id), extra.get("start_ticks")
        # A live leader with another start time is a new process that reuses the pid.
        leader = start_ticks(sid)
        if (leader is None or leader == ticks) and session_members(sid):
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


def _run_tool(cmd: list[str], timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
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

    def _tool(self, name: str) -> str:
        folder = self.settings.slurm_bin_dir
        return str(Path(folder) / name) if folder else name

    def run_line(self, spec: LaunchSpec) -> list[str]:
        """What the batch script runs: ``srun --mpi=pmix lbdem ...``, or mpirun without pmix."""
        s = self.settings
        solver = [str(solver_path(s)), spec.case, "-output", spec.output]
        if spec.restart is not None:
            solver += ["-restart", spec.restart]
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
        try:
            out = _run_tool(cmd, timeout=60)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise LaunchError(f"could not run sbatch: {exc}") from exc
        if out.returncode != 0:
            raise LaunchError(f"sbatch exited {out.returncode}: {out.stderr.strip()[-500:]}")
        slurm_id = out.stdout.strip().split(";")[0]
        if not slurm_id.isdigit():
            raise LaunchError(f"sbatch answered no job id: {out.stdout.strip()[-200:]!r}")
        return Handle(slurm_id, state={"log": spec.log_path, "offset": offset, "limit": spec})

    # What Slurm says about a job.

    def query(self, slurm_id: str) -> tuple[str, str]:
        """The job's state and reason (squeue while Slurm holds it, then sacct); ("", "")
        when neither knows it (yet)."""
        try:
            out = _run_tool(
                [self._tool("squeue"), "-h", "-j", slurm_id, "--states=all", "-o", "%T|%r"]
            )
        except (OSError, subprocess.TimeoutExpired):
            return "", ""
        line = out.stdout.strip().splitlines()
        if out.returncode == 0 and line:
            state, _, reason = line[0].partition("|")
            return state.strip().split()[0], reason.strip()
        return self._sacct(slurm_id)

    def _sacct(self, slurm_id: str) -> tuple[str, str]:
        try:
            out = _run_tool(
                [self._tool("sacct"), "-n", "-P", "-X", "-j", slurm_id, "-o", "State,Reason"]
            )
        except (OSError, subprocess.TimeoutExpired):
            return "", ""
        lines = [x for x in out.stdout.splitlines() if x.strip()]
        if out.returncode != 0 or not lines:
            return "", ""
        state, _, reason = lines[0].partition("|")
        return state.split()[0] if state.strip() else "", reason.strip()

    def _details(self, slurm_id: str) -> dict[str, str]:
        """``scontrol show job`` as key=value pairs (empty once Slurm forgot the job)."""
        try:
            out = _run_tool([self._tool("scontrol"), "show", "job", "-o", slurm_id])
        except (OSError, subprocess.TimeoutExpired):
            return {}
        if out.returncode != 0:
            return {}
        pairs = {}
        for item in out.stdout.split():
            key, sep, value = item.partition("=")
            if sep:
                pairs[key] = value
        return pairs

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
        state = details.get("JobState", state) or state
        code = handle.state.get("code")  # the batch script's own "# exit N" line
        lost = state in ("PREEMPTED", "NODE_FAIL", "BOOT_FAIL")
        if code is None and not lost and ":" in details.get("ExitCode", ""):
            exit_code, sig = (int(x) for x in details["ExitCode"].split(":")[:2])
            code = -sig if sig else exit_code
        code = timeout_exit_code(code, state, handle.state.get("solver_end"))
        spec: LaunchSpec = handle.state["limit"]
        where = f"Slurm job {handle.launcher_id}"
        if state == "TIMEOUT":
            return Ended(
                code,
                "stopped",
                f"{where} reached its time limit (TIMEOUT, --time="
                f"{details.get('TimeLimit') or time_minutes(spec.time_limit)})",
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
        try:
            out = _run_tool([self._tool("squeue"), "-h", "-n", _job_name(job_id), "-o", "%i"])
            ids.update(x.strip() for x in out.stdout.split() if x.strip().isdigit())
        except (OSError, subprocess.TimeoutExpired):
            pass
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
    "SlurmLauncher",
    "batch_script",
    "launcher_for",
    "solver_env",
    "time_minutes",
]
