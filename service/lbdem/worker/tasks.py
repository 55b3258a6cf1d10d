"""The run task, and the reaper that requeues jobs whose worker died.

A message carries only the job id; the task re-reads the record on disk. The task may be
delivered more than once (a requeue after a lost worker, Redis's visibility timeout, the
reaper): a lease in Redis makes sure only one delivery runs the job at a time, and a job that
has ended is never run again.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from celery import signals
from celery.utils.log import get_task_logger
from redis.exceptions import LockError
from redis.lock import Lock

from ..config import settings
from ..forks import Keeper
from ..jobs import (
    CASE,
    CHECKPOINT,
    LOG,
    RESULT,
    Coordination,
    IllegalTransition,
    JobRecord,
    JobStore,
    fail,
    finish,
    now,
    renew,
    send,
    start,
)
from ..launchers import Ended, Handle, Launcher, LaunchError, LaunchSpec, launcher_for
from ..reuse import result_fingerprint
from ..schema import TERMINAL, Attempt, Progress, read_case_file
from ..solver import (
    EXIT_COMPLETED,
    EXIT_REFUSED,
    EXIT_STOPPED,
    EXIT_UNSTABLE,
    last_error_line,
)
from .celery import app

logger = get_task_logger(__name__)


class _Skip(Exception):
    """This delivery has nothing to do (the job ended, or was given up)."""


@dataclass
class _Watch:
    """What the monitor thread found while the solver ran."""

    cancelled: bool = False
    #: Stopped by request (POST /jobs/{id}/stop): ended with a checkpoint, resumable.
    stopped: bool = False
    timed_out: bool = False
    lease_lost: bool = False
    complete: bool = False


def _store() -> JobStore:
    return JobStore(settings.data_dir)


def _coord() -> Coordination:
    return Coordination(settings.redis_url)


@app.task(  # type: ignore[untyped-decorator]
    bind=True,
    name="lbdem.run_job",
    acks_late=True,
    reject_on_worker_lost=True,
    ignore_result=True,
    max_retries=None,
)
def run_job(self: Any, job_id: str) -> str:
    """Run one job to its end; safe to deliver more than once."""
    store, coord = _store(), _coord()
    record = store.get(job_id)
    if record is None:
        logger.warning("job %s: no record, nothing to run", job_id)
        return "missing"
    if record.status in TERMINAL:
        return f"already {record.status}"
    token = f"{self.request.hostname}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
    lease = coord.lease(job_id, settings.lease_ttl)
    if not _wait_for_lease(lease, store, job_id, token):
        record = store.get(job_id)
        if record is None or record.status in TERMINAL:
            return "ended elsewhere"
        # Another live worker runs it; look again later in case that one dies.
        logger.info("job %s: running elsewhere (%s), retrying later", job_id, coord.holder(job_id))
        raise self.retry(countdown=settings.lease_ttl)
    try:
        return _execute(store, coord, lease, job_id, self.request.hostname or "worker")
    except _Skip as skip:
        return str(skip)
    except Exception as exc:  # a bug or a broken job folder: end the job with the reason
        logger.exception("job %s: worker error", job_id)
        try:
            return _finish(store, job_id, "failed", f"worker error: {exc!r}", None)
        except IllegalTransition as ended:  # it ended meanwhile: that end stands
            return str(ended)
    finally:
        with contextlib.suppress(LockError):  # not ours any more: nothing to give back
            lease.release()


def _wait_for_lease(lease: Lock, store: JobStore, job_id: str, token: str) -> bool:
    """Take the lease; wait up to one lease period for a dead holder's lease to expire."""
    deadline = time.monotonic() + settings.lease_ttl + 1.0
    while True:
        if lease.acquire(blocking=False, token=token):
            return True
        record = store.get(job_id)
        if record is None or record.status in TERMINAL or time.monotonic() > deadline:
            return False
        time.sleep(min(0.5, settings.poll_interval))


#: Outcomes of attempts lost through no fault of the job; LBDEM_MAX_ATTEMPTS of them fail it.
LOST = "worker lost"
LOST_TO_LAUNCHER = "lost: "


def _lost_count(rec: JobRecord) -> int:
    return sum(
        1 for a in rec.attempts if a.outcome and (a.outcome == LOST or a.outcome.startswith("lost"))
    )


def _new_attempt(rec: JobRecord, worker: str, launcher: str) -> None:
    """Append a new attempt (or fail the job when too many were lost) and mark it running."""
    if _lost_count(rec) >= settings.max_attempts:
        fail(rec, f"gave up: the job lost its worker {_lost_count(rec)} times")
        return
    rec.attempts.append(
        Attempt(
            attempt=len(rec.attempts) + 1,
            worker=worker,
            pid=os.getpid(),
            started_at=now(),
            launcher=launcher,
        )
    )
    start(rec)
    rec.progress = Progress(steps=rec.progress.steps)
    rec.solver_pid = rec.solver_create_time = rec.solver_start_ticks = None


def _begin(store: JobStore, job_id: str, worker: str, launcher: str = "local") -> JobRecord:
    """Move the record to running with a new attempt, ending what a lost attempt left."""
    leftover: list[tuple[str, str | None, dict[str, Any]]] = []

    def change(rec: JobRecord) -> None:
        if rec.status in TERMINAL:
            raise _Skip(f"already {rec.status}")
        if rec.cancel_requested:
            finish(rec, "cancelled", "cancelled before it started")
            return
        for lost in rec.attempts:
            if lost.ended_at is None:
                lost.ended_at, lost.outcome = now(), LOST
                if lost.launcher == "local":
                    if rec.solver_pid is not None:
                        extra = {
                            "create_time": rec.solver_create_time,
                            "start_ticks": rec.solver_start_ticks,
                        }
                        leftover.append(("local", str(rec.solver_pid), extra))
                else:
                    leftover.append((lost.launcher, lost.launcher_id, {}))
        _new_attempt(rec, worker, launcher)

    record = store.update(job_id, change)
    for kind, launcher_id, extra in leftover:
        said = launcher_for(settings, kind).end_lost(launcher_id, job_id, extra)
        if said:
            _log(store.folder(job_id) / LOG, said)
    if record.status != "running":
        raise _Skip(record.status)
    return record


def _again(
    store: JobStore, job_id: str, worker: str, launcher: str, outcome: str, code: int | None
) -> JobRecord:
    """End the current attempt with that outcome and begin the next one."""

    def change(rec: JobRecord) -> None:
        if rec.attempts:
            last = rec.attempts[-1]
            last.ended_at, last.outcome, last.exit_code = now(), outcome, code
        if rec.cancel_requested:
            finish(rec, "cancelled", "cancelled by request")
            return
        _new_attempt(rec, worker, launcher)

    record = store.update(job_id, change)
    if record.status != "running":
        raise _Skip(record.status)
    return record


class _LeaseKeeper:
    """Renews the lease from a thread while the task does slow work before the monitor takes
    over: ending the solver a lost attempt left (up to the cancel grace) and starting mpirun.
    Without it the lease can lapse meanwhile, and another delivery would take the job and
    count this live attempt as lost."""

    def __init__(self, lease: Lock, job_id: str) -> None:
        self.lease, self.job_id = lease, job_id
        self.lost = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(settings.lease_ttl / 3):
            try:
                if not renew(self.lease):
                    self.lost = True
                    return
            except Exception as exc:  # Redis away for a moment: try again
                logger.warning("job %s: lease keeper: %s", self.job_id, exc)

    def __enter__(self) -> _LeaseKeeper:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()


def _execute(store: JobStore, coord: Coordination, lease: Lock, job_id: str, worker: str) -> str:
    launcher = launcher_for(settings)
    with _LeaseKeeper(lease, job_id):  # ending a lost attempt may take a while
        record = _begin(store, job_id, worker, launcher.name)
    folder = store.folder(job_id)
    log_path = folder / LOG
    case = read_case_file((folder / CASE).read_text())
    limit = min(settings.max_wall_time, case.run.max_wall_time or settings.max_wall_time)
    from_start = ""  # why this delivery runs from the start although a checkpoint was there
    kept = Keeper(folder, settings.keep_checkpoints)  # what a fork may start from
    while True:
        attempt = len(record.attempts)
        # a fork starts from the checkpoint its parent's gave it (api/routes/jobs.py: fork)
        goes_on = attempt > 1 or record.forked_from is not None
        with _LeaseKeeper(lease, job_id) as keeper:  # until the monitor renews it
            restart = _restart_file(folder) if goes_on and not from_start else None
            if restart is None and record.forked_from is not None:
                message = "the fork's checkpoint or result file is missing from its folder"
                return _finish(store, job_id, "failed", message, None)
            if restart is None:
                for name in (RESULT, CHECKPOINT, CHECKPOINT + ".tmp"):
                    (folder / name).unlink(missing_ok=True)
            else:
                _log(log_path, f"attempt {attempt}: resuming from {restart.name}")
            if keeper.lost:
                logger.error("job %s: lease lost while starting; leaving it to its holder", job_id)
                return "lease lost"
            spec = LaunchSpec(
                job_id=job_id,
                folder=folder,
                ranks=record.ranks,
                case=CASE,
                output=RESULT,
                log_path=log_path,
                time_limit=limit + settings.wall_time_slack,
                restart=restart.name if restart is not None else None,
                fork=record.forked_from is not None and restart is not None,
            )
            try:
                handle = launcher.start(spec)
            except LaunchError as exc:
                return _finish(store, job_id, "failed", str(exc), None)

            def note(rec: JobRecord, handle: Handle = handle) -> None:
                rec.solver_pid, rec.solver_create_time = handle.pid, handle.create_time
                rec.attempts[-1].launcher_id = handle.launcher_id

            store.update(job_id, note)
            watch = _Watch()
            monitor = threading.Thread(
                target=_monitor,
                args=(coord, lease, job_id, launcher, handle, watch, spec.time_limit, kept),
            )
            monitor.start()
        end: dict[str, Any] = {}
        try:
            end = _follow(store, job_id, launcher.follow(handle))
            ended = launcher.wait(handle)
        except BaseException:
            watch.complete = True
            monitor.join()
            launcher.end(handle, settings.cancel_grace)
            with contextlib.suppress(Exception):
                launcher.wait(handle)
            raise
        watch.complete = True
        monitor.join()
        _keep(kept, job_id)  # the checkpoint a stop or a time limit wrote as the attempt ended
        if watch.lease_lost:
            logger.error("job %s: lease lost mid-run; leaving the record to its new holder", job_id)
            return "lease lost"
        code = ended.code
        if ended.again and not watch.cancelled:
            _log(log_path, f"attempt {attempt}: {ended.message}; running it again")
            lost = LOST_TO_LAUNCHER + str(ended.message)
            record = _again(store, job_id, worker, launcher.name, lost, code)
            continue
        if code == EXIT_REFUSED and restart is not None and not watch.cancelled:
            reason = last_error_line(log_path) or "refused"
            if record.forked_from is not None:  # from the start it would be no fork
                message = f"the solver refused the fork's checkpoint: {reason}"
                return _finish(store, job_id, "failed", message, code)
            from_start = f"the solver refused the checkpoint ({reason}), so it ran from the start"
            _log(log_path, f"attempt {attempt}: {from_start}")
            record = _again(store, job_id, worker, launcher.name, "checkpoint refused", code)
            continue
        status, message = _outcome(code, end, watch, limit, log_path, ended)
        if from_start:
            message = f"{message}; {from_start}"
        return _finish(store, job_id, status, message, code)


def _follow(store: JobStore, job_id: str, events: Iterator[dict[str, Any]]) -> dict[str, Any]:
    """Turn progress lines into the record until the output ends; returns the end event."""
    last_write = 0.0
    end: dict[str, Any] = {}
    pending = None  # the latest line not yet in the record
    for event in events:
        kind = event["event"]
        if kind == "end":
            end = event
            continue
        pending = _apply_event(event)
        if kind in ("start", "waiting") or (
            time.monotonic() - last_write >= settings.progress_write_interval
        ):
            store.update(job_id, pending)
            pending, last_write = None, time.monotonic()
    if pending is not None:  # the run's last progress line (what it reached) is kept
        store.update(job_id, pending)
    return end


def _apply_rule(p: Progress, event: dict[str, Any]) -> None:
    """The stop rule's measure of a start or progress line (steps, s or L/W)."""
    if event.get("rule") in ("steps", "time", "L_over_W"):
        p.rule = event["rule"]
    for key in ("reached", "asked"):
        if isinstance(event.get(key), int | float):
            setattr(p, key, float(event[key]))


def _apply_event(event: dict[str, Any]) -> Any:
    def change(rec: JobRecord) -> None:
        if event["event"] == "waiting":
            rec.message = str(event.get("message", ""))
            return
        if event["event"] == "start":
            rec.message = ""
            rec.modules = [str(m) for m in event.get("modules", [])]
            rec.progress.steps = int(event.get("steps", rec.progress.steps))
            _apply_rule(rec.progress, event)
            return
        p = rec.progress
        p.step = int(event.get("step", p.step))
        p.steps = int(event.get("steps", p.steps))
        for key in ("L_over_W", "time", "wall", "mlups"):
            if isinstance(event.get(key), int | float):
                setattr(p, key, float(event[key]))
        _apply_rule(p, event)
        if isinstance(event.get("fraction"), int | float):
            p.fraction = min(1.0, float(event["fraction"]))
        left = event.get("seconds_left")
        p.eta_seconds = float(left) if isinstance(left, int | float) else None

    return change


def _monitor(
    coord: Coordination,
    lease: Lock,
    job_id: str,
    launcher: Launcher,
    handle: Handle,
    watch: _Watch,
    limit: float,
    kept: Keeper | None = None,
) -> None:
    """Renew the lease, watch for a cancel and the wall-time limit (unless the launcher keeps
    it itself), and keep each new checkpoint; end the attempt on a cancel or the limit."""
    started = time.monotonic()
    renewed = started
    while not watch.complete:
        time.sleep(settings.poll_interval)
        try:
            if time.monotonic() - renewed >= settings.lease_ttl / 3:
                if not renew(lease):
                    watch.lease_lost = True
                renewed = time.monotonic()
            if not watch.lease_lost and coord.cancel_requested(job_id):
                watch.cancelled = True
            elif not watch.lease_lost and coord.stop_requested(job_id):
                watch.stopped = True
        except Exception as exc:  # Redis away for a moment: keep the solver running.
            logger.warning("job %s: monitor: %s", job_id, exc)
            continue
        if kept is not None:
            _keep(kept, job_id)
        if not launcher.enforces_time_limit and time.monotonic() - started > limit:
            watch.timed_out = True
        if watch.cancelled or watch.stopped or watch.timed_out or watch.lease_lost:
            if not launcher.end(handle, settings.cancel_grace):
                logger.error("job %s: solver processes survived SIGKILL", job_id)
            return


def _outcome(
    code: int | None,
    end: dict[str, Any],
    watch: _Watch,
    limit: float,
    log_path: Path,
    ended: Ended | None = None,
) -> tuple[str, str]:
    """The job's end state and message from the exit code, the end line and the monitor."""
    step = end.get("step")
    at = f" at step {step}" if step is not None else ""
    said = str(end.get("message", "")).strip()
    if watch.cancelled:
        return "cancelled", f"cancelled by request{at}"
    if watch.stopped:
        return "stopped", f"stopped by request{at}; resumable from its checkpoint"
    if ended is not None and ended.status is not None:
        message = f"{ended.message}{at}"
        if ended.status == "stopped":
            message += "; resumable from its checkpoint"
        return ended.status, message
    if watch.timed_out:
        return "stopped", f"stopped at the wall-time limit of {limit:g} s{at}"
    if code == EXIT_COMPLETED:
        return "completed", said or "completed"
    if code == EXIT_UNSTABLE:
        return "unstable", said or f"unstable{at}"
    if code == EXIT_STOPPED:
        return "stopped", f"stopped{at}: {said or 'by a signal or its time limit'}"
    error = last_error_line(log_path) or said
    if code == EXIT_REFUSED:
        return "failed", f"refused: {error}"
    if code is None:
        return "failed", f"the solver's exit code is unknown{at}: {error or 'see the log'}"
    if code < 0:
        return "failed", f"solver killed by signal {-code}{at}"
    return "failed", f"solver exited {code}{at}: {error or 'see the log'}"


def _keep(kept: Keeper, job_id: str) -> None:
    """Keep the job's checkpoint if it is new; a failure is logged, never the job's end."""
    try:
        kept.look()
    except Exception as exc:
        logger.warning("job %s: checkpoint not kept: %s", job_id, exc)


def _note_lineage(store: JobStore, job_id: str) -> None:
    """A fork's result names its parent and step (root attributes forked_from_job and
    forked_from_step), which the solver does not know."""
    record = store.get(job_id)
    path = store.folder(job_id) / RESULT
    if record is None or record.forked_from is None or not path.is_file():
        return
    import h5py

    try:
        with h5py.File(path, "r+") as f:
            f.attrs["forked_from_job"] = record.forked_from.job
            f.attrs["forked_from_step"] = record.forked_from.step
    except OSError as exc:
        logger.warning("job %s: lineage not written to the result: %s", job_id, exc)


def _finish(store: JobStore, job_id: str, status: str, message: str, code: int | None) -> str:
    folder = store.folder(job_id)
    _note_lineage(store, job_id)
    fingerprint = None
    if status == "completed":  # what exact reuse finds it by (lbdem.reuse)
        try:
            fingerprint = result_fingerprint((folder / CASE).read_text(), folder / RESULT)
        except (OSError, KeyError, ValueError) as exc:
            logger.warning("job %s: no fingerprint: %s", job_id, exc)

    def change(rec: JobRecord) -> None:
        rec.fingerprint = fingerprint
        finish(rec, status, message, code)
        rec.result_available = (store.folder(job_id) / RESULT).exists()
        if rec.attempts:
            last = rec.attempts[-1]
            last.ended_at, last.outcome, last.exit_code = now(), status, code
        if status == "completed" and rec.progress.steps:
            rec.progress.step = max(rec.progress.step, rec.progress.steps)
            rec.progress.fraction, rec.progress.eta_seconds = 1.0, 0.0

    store.update(job_id, change)
    logger.info("job %s: %s: %s", job_id, status, message)
    return status


def _restart_file(folder: Path) -> Path | None:
    """The checkpoint of a lost attempt, if the solver wrote one (it writes them atomically)."""
    path = folder / CHECKPOINT
    return (
        path if path.is_file() and path.stat().st_size > 0 and (folder / RESULT).is_file() else None
    )


def _log(path: Path, line: str) -> None:
    with open(path, "a") as f:
        f.write(f"# {now().isoformat()} {line}\n")


# The reaper: in each worker's main process, requeue running jobs whose lease has expired.


def reap(coord: Coordination, store: JobStore) -> list[str]:
    """Requeue the jobs nobody will run otherwise: running ones whose worker is gone (no
    lease, no update for a lease period), and queued ones whose message is in no queue (lost
    between the record and the broker, or with Redis's data)."""
    requeued = []
    records = store.all()
    for record in records:
        if record.status != "running" or coord.holder(record.id) is not None:
            continue
        if (now() - record.updated_at).total_seconds() < settings.lease_ttl:
            continue
        if coord.mark_requeued(record.id, len(record.attempts), settings.lease_ttl * 4):
            send(record.id, settings.queue)
            requeued.append(record.id)
            logger.warning("job %s: its worker is gone; requeued", record.id)
    stale = [
        r
        for r in records
        if r.status == "queued" and (now() - r.updated_at).total_seconds() > 2 * settings.lease_ttl
    ]
    if stale:
        present = coord.queued_job_ids(settings.queue)
        for record in stale:
            if record.id in present or coord.holder(record.id) is not None:
                continue
            if coord.mark_requeued(record.id, len(record.attempts), settings.lease_ttl * 4):
                send(record.id, settings.queue)
                requeued.append(record.id)
                logger.warning("job %s: queued without a message; requeued", record.id)
    return requeued


_reaper_stop = threading.Event()


def _reaper_loop(hostname: str) -> None:
    coord, store = _coord(), _store()
    period = settings.lease_ttl / 2
    while not _reaper_stop.is_set():
        try:
            coord.worker_alive(hostname, period * 3)
            reap(coord, store)
        except Exception as exc:
            logger.warning("reaper: %s", exc)
        _reaper_stop.wait(period)


@signals.worker_ready.connect  # type: ignore[untyped-decorator]
def _start_reaper(sender: Any = None, **_: Any) -> None:
    hostname = getattr(sender, "hostname", None) or "worker"
    threading.Thread(target=_reaper_loop, args=(hostname,), daemon=True, name="reaper").start()


@signals.worker_shutdown.connect  # type: ignore[untyped-decorator]
def _stop_reaper(**_: Any) -> None:
    _reaper_stop.set()
