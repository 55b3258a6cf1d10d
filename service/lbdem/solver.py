"""Running the solver binary: ``-check``, ``mpirun`` in its own session, progress, exit codes.

No shell anywhere: every command is an argument list. A run starts in a new session
(``start_new_session``), so the whole tree it makes (``mpirun`` and every rank) can be found
by its session id and ended together.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import psutil

from .config import Settings
from .schema import CheckReport

#: Exit codes of the solver (DESIGN.md 6) and the end state each one means.
EXIT_COMPLETED, EXIT_ERROR, EXIT_REFUSED, EXIT_UNSTABLE, EXIT_STOPPED = 0, 1, 2, 3, 4
EXIT_MEANING = {
    EXIT_COMPLETED: "completed",
    EXIT_ERROR: "failed",
    EXIT_REFUSED: "refused",
    EXIT_UNSTABLE: "unstable",
    EXIT_STOPPED: "stopped",
}


class SolverError(RuntimeError):
    """The solver could not be run or answered something unreadable."""


def solver_path(settings: Settings) -> Path:
    """The solver binary."""
    return Path(settings.solver).resolve()


def check_command(settings: Settings, case_path: Path, ranks: int = 1) -> list[str]:
    """``lbdem CASE -check -check_ranks R``: one process checks the case and its process grid
    for R ranks, without starting them (a job of 512 ranks is checked on the API's host)."""
    return [str(solver_path(settings)), str(case_path), "-check", "-check_ranks", str(ranks)]


def run_command(
    settings: Settings,
    ranks: int,
    case_path: str | Path,
    output: str | Path,
    restart: str | Path | None = None,
    fork: bool = False,
) -> list[str]:
    """``mpirun -n R [extra] lbdem CASE -output FILE [-restart CHECKPOINT [-fork]]``."""
    cmd = [settings.mpirun, *settings.mpirun_extra_args, "-n", str(ranks)]
    cmd += [str(solver_path(settings)), str(case_path), "-output", str(output)]
    if restart is not None:
        cmd += ["-restart", str(restart), *(["-fork"] if fork else [])]
    return cmd


def solver_env() -> dict[str, str]:
    """The environment for solver processes: ours, with HDF5 file locking off."""
    env = dict(os.environ)
    env.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")
    return env


def parse_json_object(text: str) -> dict[str, Any] | None:
    """The last line of text that is one JSON object, if any."""
    for line in reversed(text.splitlines()):
        line = line.strip()
        if line.startswith("{"):
            try:
                value = json.loads(line)
            except ValueError:
                continue
            if isinstance(value, dict):
                return value
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def check_case(settings: Settings, case_yaml: str, ranks: int = 1) -> CheckReport:
    """Ask the solver whether it would run this case on this many ranks (``-check``)."""
    binary = solver_path(settings)
    if not os.access(binary, os.X_OK):
        raise SolverError(f"solver binary not found or not executable: {binary}")
    with tempfile.TemporaryDirectory(prefix="lbdem-check-") as tmp:
        case_path = Path(tmp) / "case.yaml"
        case_path.write_text(case_yaml)
        try:
            proc = subprocess.run(
                check_command(settings, case_path, ranks),
                cwd=tmp,
                capture_output=True,
                text=True,
                timeout=settings.check_timeout,
                env=solver_env(),
                stdin=subprocess.DEVNULL,
                check=False,
            )
        except subprocess.TimeoutExpired as exc:
            raise SolverError(f"solver -check took longer than {settings.check_timeout} s") from exc
    report = parse_json_object(proc.stdout)
    if report is None or "ok" not in report:
        tail = (proc.stderr or proc.stdout).strip()[-2000:]
        raise SolverError(f"solver -check exited {proc.returncode} without a report: {tail}")
    result = CheckReport.model_validate(report)
    if not result.ok and not result.errors and proc.stderr.strip():
        result.errors = [proc.stderr.strip()[-2000:]]
    return result


def parse_event(line: str) -> dict[str, Any] | None:
    """A progress line of the solver as a dict, or None for any other line."""
    line = line.strip()
    if not line.startswith("{"):
        return None
    try:
        value = json.loads(line)
    except ValueError:
        return None
    if isinstance(value, dict) and isinstance(value.get("event"), str):
        return value
    return None


# Process trees: a run's session and everything in it (psutil).

#: How far two readings of one process's start time may differ. psutil's ``create_time`` is
#: the boot time plus the start in clock ticks since boot; Linux gives the boot time in whole
#: seconds and moves it by one when the clock is stepped. A pid is reused only after its
#: process has ended, which a solver's mpirun does not within a second of its start.
SAME_START = 1.0


def create_time(pid: int) -> float | None:
    """When the process started (seconds since the epoch), to tell it from a reused pid;
    None when there is no such process."""
    try:
        return float(psutil.Process(pid).create_time())
    except psutil.Error:
        return None


def ticks_to_time(ticks: int) -> float:
    """A start in clock ticks since boot (what records before psutil kept) as a create time."""
    return float(psutil.boot_time()) + ticks / os.sysconf("SC_CLK_TCK")


def same_start(a: float | None, b: float | None) -> bool:
    """Whether two create times are those of one process."""
    return a is not None and b is not None and abs(a - b) <= SAME_START


def tree(sid: int) -> list[psutil.Process]:
    """The live (not zombie) processes of a run: its session, where mpirun and its ranks stay
    even when a rank's parent has died (it is re-parented then, so no longer in the leader's
    tree), and the leader's descendants, which are there too should one have left the session."""
    found: dict[int, psutil.Process] = {}
    for proc in psutil.process_iter():
        try:
            if os.getsid(proc.pid) == sid:
                found[proc.pid] = proc
        except OSError:  # ended meanwhile
            continue
    if sid in found:
        with contextlib.suppress(psutil.Error):
            found.update((p.pid, p) for p in found[sid].children(recursive=True))
    live = []
    for proc in found.values():
        with contextlib.suppress(psutil.Error):
            if proc.status() != psutil.STATUS_ZOMBIE:
                live.append(proc)
    return live


def session_members(sid: int) -> list[int]:
    """The pids of :func:`tree`."""
    return sorted(p.pid for p in tree(sid))


def signal_tree(sid: int, sig: int) -> None:
    """Send a signal to every live process of the run (psutil checks each pid is still the
    process it listed)."""
    for proc in tree(sid):
        with contextlib.suppress(psutil.Error):
            proc.send_signal(sig)


def _own_child(proc: psutil.Process) -> bool:
    """Whether the process is a child of this one: psutil must not wait for it, as it would
    reap it and take its exit code from the ``Popen`` that waits for it (``Run.wait``)."""
    try:
        return bool(proc.ppid() == os.getpid())
    except psutil.Error:
        return False


def end_session(sid: int, grace: float) -> bool:
    """SIGTERM every process of the run, SIGKILL what is left after ``grace`` seconds.

    Returns True when no process of the run remains (a zombie no longer counts).
    """
    signalled: set[tuple[psutil.Process, int]] = set()
    for sig, seconds in ((signal.SIGTERM, grace), (signal.SIGKILL, 10.0)):
        deadline = time.monotonic() + seconds
        while members := tree(sid):
            # Each process is signalled once per stage (a second SIGTERM may cut the solver's
            # checkpoint short); one started meanwhile gets its own.
            for member in members:
                if (member, sig) not in signalled:
                    signalled.add((member, sig))
                    with contextlib.suppress(psutil.Error):
                        member.send_signal(sig)
            left = deadline - time.monotonic()
            if left <= 0:
                break
            others = [p for p in members if not _own_child(p)]
            if len(others) < len(members):  # our own child's end shows on the next look
                left = min(left, 0.05)
            if others:
                psutil.wait_procs(others, timeout=left)
            else:
                time.sleep(left)
        else:
            return True
    return not tree(sid)


@dataclass
class Run:
    """One solver process tree with its combined output going to a log file."""

    cmd: list[str]
    cwd: Path
    log_path: Path
    proc: subprocess.Popen[str] | None = None
    create_time: float | None = None
    events_seen: list[str] = field(default_factory=list)
    #: Where lines that are not progress events go too (the terminal of a local run).
    echo: IO[str] | None = None
    _log: IO[str] | None = None

    def start(self) -> None:
        """Start the tree in a new session."""
        self._log = open(self.log_path, "a", buffering=1)  # noqa: SIM115 (closed in wait)
        self._log.write("$ " + " ".join(self.cmd) + "\n")
        self.proc = subprocess.Popen(
            self.cmd,
            cwd=self.cwd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
            env=solver_env(),
        )
        self.create_time = create_time(self.proc.pid)

    @property
    def pid(self) -> int:
        assert self.proc is not None
        return self.proc.pid

    def events(self) -> Iterator[dict[str, Any]]:
        """Every progress line until the output ends; every line goes to the log."""
        assert self.proc is not None and self.proc.stdout is not None and self._log is not None
        for line in self.proc.stdout:
            self._log.write(line)
            event = parse_event(line)
            if event is not None:
                self.events_seen.append(str(event["event"]))
                yield event
            elif self.echo is not None:
                self.echo.write(line)

    def stop(self, grace: float) -> bool:
        """End the whole tree (SIGTERM, then SIGKILL after grace); True when none is left."""
        return end_session(self.pid, grace)

    def wait(self) -> int:
        """Wait for the exit code (negative: killed by that signal)."""
        assert self.proc is not None
        code = self.proc.wait()
        if self._log is not None:
            self._log.write(f"# exit {code}\n")
            self._log.close()
            self._log = None
        return code


def last_error_line(log_path: Path) -> str:
    """What the last run in a log said went wrong: the solver's own ``lbdem: error: ...`` line,
    else the first lines that are not progress (an mpirun complaint, say)."""
    try:
        lines = log_path.read_text(errors="replace").splitlines()
    except FileNotFoundError:
        return ""
    starts = [i for i, line in enumerate(lines) if line.startswith("$ ")]
    lines = lines[starts[-1] + 1 :] if starts else lines
    said = [
        line.strip()
        for line in lines
        if line.strip() and line[0] not in "{#$" and set(line.strip()) != {"-"}
    ]
    for line in reversed(said):
        if "error:" in line:
            return line
    return " ".join(said[:4])[:500]


def version_info(settings: Settings) -> dict[str, str]:
    """The solver's ``-version`` line (after PETSc's banner): ``solver_version``, ``git_commit``,
    ``build_flags`` and the libraries it runs on, the provenance it writes into every result."""
    binary = solver_path(settings)
    if not os.access(binary, os.X_OK):
        raise SolverError(f"solver binary not found or not executable: {binary}")
    try:
        proc = subprocess.run(
            [str(binary), "-version"],
            capture_output=True,
            text=True,
            timeout=settings.check_timeout,
            env=solver_env(),
            stdin=subprocess.DEVNULL,
            check=False,
        )
    except (OSError, subprocess.SubprocessError) as exc:
        raise SolverError(f"solver -version did not run: {exc}") from exc
    for line in proc.stdout.splitlines():
        event = parse_event(line)
        if event is not None and event["event"] == "version":
            return {k: str(v) for k, v in event.items() if k != "event"}
    tail = (proc.stderr or proc.stdout).strip()[-300:]
    raise SolverError(f"solver -version printed no version line (exit {proc.returncode}): {tail}")
