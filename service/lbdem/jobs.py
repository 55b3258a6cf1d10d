"""The durable job record on disk, and the leases and flags kept in Redis.

Each job has its own folder ``<data_dir>/jobs/<id>/`` with server-chosen file names:
``job.json`` (the record, replaced atomically), ``case.yaml``, ``check.json``, ``solver.log``
and ``result.h5``. Read-modify-write updates hold an advisory lock on ``job.lock``, so the
API's cancel and the worker's progress never overwrite each other. Redis holds what may be
lost with it: the lease (which worker runs a job now), cancel flags and worker heartbeats.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import redis
from redis.exceptions import LockNotOwnedError
from redis.lock import Lock

from .schema import TERMINAL, JobPublic, JobStatus

if TYPE_CHECKING:
    from .config import Settings

JOB_ID = re.compile(r"^[0-9a-f]{32}$")
JOB_ID_IN_TEXT = re.compile(r"(?<![0-9a-f])[0-9a-f]{32}(?![0-9a-f])")
RECORD = "job.json"
CASE = "case.yaml"
CHECK = "check.json"
LOG = "solver.log"
RESULT = "result.h5"
#: The solver's default checkpoint name for the result file (``<file>.checkpoint.h5``).
CHECKPOINT = RESULT + ".checkpoint.h5"


def now() -> datetime:
    """The current time, UTC."""
    return datetime.now(UTC)


class JobRecord(JobPublic):
    """The record on disk: the public view plus what only the service needs."""

    owner: str = ""
    solver_pid: int | None = None
    #: When the solver's mpirun started (psutil's create_time, seconds since the epoch).
    solver_create_time: float | None = None
    #: Its start in clock ticks since boot, as records written before psutil kept it.
    solver_start_ticks: int | None = None

    def public(self) -> JobPublic:
        """The view the API returns."""
        return JobPublic.model_validate(self.model_dump(include=set(JobPublic.model_fields)))


def atomic_write(path: Path, data: bytes) -> None:
    """Write a file so that readers see the old or the new content, never a part."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


class JobStore:
    """Job folders under one data directory."""

    def __init__(self, data_dir: Path) -> None:
        self.root = Path(data_dir) / "jobs"
        self.root.mkdir(parents=True, exist_ok=True)

    def folder(self, job_id: str) -> Path:
        """The folder of a job; ValueError for anything that is not a job id."""
        if not JOB_ID.match(job_id):
            raise ValueError(f"not a job id: {job_id!r}")
        return self.root / job_id

    def new_id(self) -> str:
        """A fresh job id."""
        return uuid.uuid4().hex

    def create(
        self,
        record: JobRecord,
        files: dict[str, bytes],
        prepare: Callable[[Path], None] | None = None,
    ) -> None:
        """Make the job's folder with its files (and what ``prepare`` puts there), then its
        record (the record comes last)."""
        folder = self.folder(record.id)
        folder.mkdir(parents=True)
        for name, data in files.items():
            atomic_write(folder / name, data)
        if prepare is not None:
            prepare(folder)
        self.save(record)

    def save(self, record: JobRecord) -> None:
        """Write the record atomically."""
        record.updated_at = now()
        atomic_write(self.folder(record.id) / RECORD, record.model_dump_json(indent=1).encode())

    def get(self, job_id: str) -> JobRecord | None:
        """The record, or None when there is no such job."""
        try:
            path = self.folder(job_id) / RECORD
            return JobRecord.model_validate_json(path.read_bytes())
        except (ValueError, FileNotFoundError):
            return None

    @contextlib.contextmanager
    def locked(self, job_id: str) -> Iterator[None]:
        """Hold the job's lock (an flock on job.lock in its folder)."""
        with open(self.folder(job_id) / "job.lock", "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)

    def update(self, job_id: str, change: Callable[[JobRecord], None]) -> JobRecord:
        """Read, change and write the record under the job's lock."""
        with self.locked(job_id):
            record = self.get(job_id)
            if record is None:
                raise KeyError(job_id)
            change(record)
            self.save(record)
            return record

    def all(self) -> list[JobRecord]:
        """Every readable record, in order of submission."""
        records = []
        for entry in self.root.iterdir():
            if JOB_ID.match(entry.name):
                record = self.get(entry.name)
                if record is not None:
                    records.append(record)
        records.sort(key=lambda r: (r.seq, r.created_at))
        return records

    def remove(self, job_id: str) -> None:
        """Delete a job's folder."""
        shutil.rmtree(self.folder(job_id))


def read_json(path: Path) -> object:
    """A JSON file's content."""
    return json.loads(path.read_text())


# Redis: leases, cancel flags, worker heartbeats, submission order.


def renew(lease: Lock) -> bool:
    """Extend our lease to its full period again; False when it is not ours any more (it
    lapsed, and another worker may hold it now)."""
    try:
        return bool(lease.reacquire())
    except LockNotOwnedError:
        return False


class Coordination:
    """What the API and the workers share through Redis."""

    def __init__(self, url: str) -> None:
        self.redis = redis.Redis.from_url(url, socket_timeout=10, socket_connect_timeout=5)

    @staticmethod
    def _lease_key(job_id: str) -> str:
        return f"lbdem:lease:{job_id}"

    def lease(self, job_id: str, ttl: float) -> Lock:
        """The job's lease: which worker runs it now, for ``ttl`` seconds unless renewed.

        A redis-py Lock: ``acquire(blocking=False, token=...)`` takes it if nobody holds it,
        ``reacquire()`` (see :func:`renew`) sets its expiry to ``ttl`` again while it is
        ours, ``release()`` gives it back only if it is ours. Not thread-local: the task
        takes it, and its keeper and monitor threads renew it.
        """
        return Lock(self.redis, self._lease_key(job_id), timeout=ttl, thread_local=False)

    def holder(self, job_id: str) -> str | None:
        """Who holds the lease, if anyone."""
        value = self.redis.get(self._lease_key(job_id))
        return value.decode() if isinstance(value, bytes) else None

    def request_cancel(self, job_id: str, ttl: float) -> None:
        """Flag the job for cancelling (the worker that runs it polls the flag)."""
        self.redis.set(f"lbdem:cancel:{job_id}", "1", ex=max(1, int(ttl)))

    def cancel_requested(self, job_id: str) -> bool:
        """Whether someone asked to cancel the job."""
        return bool(self.redis.exists(f"lbdem:cancel:{job_id}"))

    def request_stop(self, job_id: str, ttl: float) -> None:
        """Flag the job for stopping: the worker ends its solver with SIGTERM, which writes a
        checkpoint (exit 4, ``stopped``), so that POST /jobs/{id}/resume goes on from it."""
        self.redis.set(f"lbdem:stop:{job_id}", "1", ex=max(1, int(ttl)))

    def stop_requested(self, job_id: str) -> bool:
        """Whether someone asked to stop the job."""
        return bool(self.redis.exists(f"lbdem:stop:{job_id}"))

    def clear_stop(self, job_id: str) -> None:
        """Forget a stop request (the job is resumed)."""
        self.redis.delete(f"lbdem:stop:{job_id}")

    def next_seq(self) -> int:
        """The next number in the order of submission."""
        return int(self.redis.incr("lbdem:seq"))

    def submit_lock(self) -> contextlib.AbstractContextManager[object]:
        """Serialises numbering and queueing, so queue order is submission order."""
        lock: contextlib.AbstractContextManager[object] = self.redis.lock(
            "lbdem:submit-lock", timeout=30, blocking_timeout=30
        )
        return lock

    def worker_alive(self, name: str, ttl: float) -> None:
        """A worker's heartbeat."""
        self.redis.set(f"lbdem:worker:{name}", now().isoformat(), ex=max(1, int(ttl)))

    def workers(self) -> list[str]:
        """Workers whose heartbeat is current."""
        return sorted(k.decode().split(":", 2)[2] for k in self.redis.scan_iter("lbdem:worker:*"))

    def queued_job_ids(self, queue: str) -> set[str]:
        """Job ids in the broker's messages: waiting in the queue or delivered, unacknowledged.

        Reads kombu's Redis layout (a list per queue and priority, the ``unacked`` hash).
        """
        raw: list[bytes | str] = []
        for key in self.redis.scan_iter(match=f"{queue}*"):
            name = key.decode(errors="replace")
            if name == queue or name.startswith(queue + "\x06\x16"):
                if self.redis.type(key) == b"list":
                    raw.extend(self.redis.lrange(key, 0, -1))
        raw.extend(self.redis.hvals("unacked"))
        ids = set()
        for item in raw:
            text = item.decode(errors="replace") if isinstance(item, bytes) else item
            ids.update(JOB_ID_IN_TEXT.findall(text))
        return ids

    def mark_requeued(self, job_id: str, attempt: int, ttl: float) -> bool:
        """True for the first of all reapers to requeue this attempt of the job."""
        key = f"lbdem:requeued:{job_id}:{attempt}"
        return bool(self.redis.set(key, "1", nx=True, ex=max(1, int(ttl))))


# The state machine. A job's status changes only here, one function per transition; the API's
# routes and the worker call them (as the FastAPI template's routes call crud.py):
#
#   (new) --enqueue--> queued --start--> running --finish--> completed | failed | unstable
#                                                            | stopped | cancelled
#   queued --stop--> stopped --resume--> queued        running --start--> running (next attempt)
#   queued --cancel--> cancelled                       queued | running --fail--> failed
#   running --stop/cancel--> running, asked to end (the solver ends: finish)
#   (new) --reuse--> completed (a study member answered by a completed job's result)
#
# A transition from a state it does not leave raises IllegalTransition (409 in the API).

#: Where a run ends: the statuses finish() may set (schema.TERMINAL).
ENDS: frozenset[str] = TERMINAL
ACTIVE: frozenset[str] = frozenset({"queued", "running"})


class IllegalTransition(ValueError):
    """A transition asked of a job in a state it does not leave that way."""

    def __init__(self, job_id: str, status: str, message: str) -> None:
        super().__init__(f"{message}; this one is {status}")
        self.job_id, self.status = job_id, status


class QueueUnavailable(RuntimeError):
    """The broker did not take the job's message (the job is failed with the reason)."""


def _require(record: JobRecord, allowed: frozenset[str], message: str) -> None:
    if record.status not in allowed:
        raise IllegalTransition(record.id, record.status, message)


def _set(record: JobRecord, status: str) -> None:
    record.status = cast(JobStatus, status)


def start(record: JobRecord) -> None:
    """queued, or running with a lost attempt behind it, to running (a new attempt)."""
    _require(record, ACTIVE, "only a queued or running job can start an attempt")
    _set(record, "running")
    record.message = ""
    record.started_at = record.started_at or now()
    record.finished_at = None


def finish(record: JobRecord, status: str, message: str, code: int | None = None) -> None:
    """queued or running to one of the end states, with the solver's exit code if it ran."""
    if status not in ENDS:
        raise ValueError(f"status = {status!r}: not an end state ({', '.join(sorted(ENDS))})")
    _require(record, ACTIVE, f"only a queued or running job can become {status}")
    _set(record, status)
    record.message, record.exit_code, record.finished_at = message, code, now()


def fail(record: JobRecord, message: str) -> None:
    """queued or running to failed, for a reason outside the solver (no exit code)."""
    finish(record, "failed", message)


def cancel(record: JobRecord) -> None:
    """queued to cancelled; running stays running, asked to end (the worker polls the flag)."""
    _require(record, ACTIVE, "only a queued or running job can be cancelled")
    if record.status == "queued":
        finish(record, "cancelled", "cancelled before it started")
    else:
        record.cancel_requested = True
        record.message = "cancel requested"


def stop(record: JobRecord) -> None:
    """queued to stopped (resume queues it again); running stays running, asked to stop."""
    _require(record, ACTIVE, "only a queued or running job can be stopped")
    if record.status == "queued":
        finish(record, "stopped", "stopped before it started; resume queues it")
    else:
        record.message = "stop requested"


def resume(record: JobRecord, has_checkpoint: bool) -> None:
    """stopped to queued, to go on from its checkpoint (or from the start without one)."""
    _require(record, frozenset({"stopped"}), "only a stopped job can be resumed")
    _set(record, "queued")
    record.finished_at, record.exit_code = None, None
    record.message = (
        "queued to resume from its checkpoint"
        if has_checkpoint
        else "queued to run again from the start (it left no checkpoint)"
    )


def forkable(record: JobRecord) -> None:
    """A fork starts from a checkpoint of a job that has stopped or ended (the job stays)."""
    _require(record, ENDS, "a job can be forked once it has stopped or ended")


def send(job_id: str, queue: str) -> None:
    """The run task's message for a job (the only place that sends one)."""
    from .worker.tasks import run_job  # the Celery app reads the broker URL on import

    run_job.apply_async((job_id,), queue=queue)


def _numbered(
    coord: Coordination, store: JobStore, status: str, fields: dict[str, Any]
) -> JobRecord:
    """A new record with the next number in submission order (under the submit lock)."""
    stamp = now()
    return JobRecord(
        id=store.new_id(),
        seq=coord.next_seq(),
        status=cast(JobStatus, status),
        created_at=stamp,
        updated_at=stamp,
        **fields,
    )


def enqueue(
    store: JobStore,
    coord: Coordination,
    queue: str,
    fields: dict[str, Any],
    files: dict[str, bytes],
    prepare: Callable[[Path], None] | None = None,
) -> JobRecord:
    """A new job (jobs, study members, forks): numbered, its folder and its record written,
    queued, its message sent, all in submission order. ``fields`` are the record's own (name,
    ranks, owner, ...); ``prepare`` puts more files in the folder before the record is written
    (a fork's). QueueUnavailable when the broker is away (the job is failed with the reason)."""
    record: JobRecord | None = None
    try:
        with coord.submit_lock():
            record = _numbered(coord, store, "queued", {"message": "queued", **fields})
            store.create(record, files, prepare)
            send(record.id, queue)
    except Exception as exc:
        if record is not None and store.get(record.id) is not None:
            reason = f"could not be queued: {exc}"
            store.update(record.id, lambda r: fail(r, reason))
        raise QueueUnavailable(str(exc)) from exc
    return record


def reuse(
    store: JobStore,
    coord: Coordination,
    source: JobRecord,
    fields: dict[str, Any],
    files: dict[str, bytes],
    prepare: Callable[[Path], None],
) -> JobRecord:
    """A new job answered by a completed job's result (``prepare`` links it into the folder):
    completed with no run, numbered in submission order as enqueue numbers."""
    _require(source, frozenset({"completed"}), "only a completed job's result can be reused")
    with coord.submit_lock():
        stamp = now()
        record = _numbered(
            coord,
            store,
            "completed",
            {
                "message": f"reused the result of job {source.id} (the same case, solver "
                "version and build): not run",
                "started_at": stamp,
                "finished_at": stamp,
                "modules": source.modules,
                "progress": source.progress.model_copy(),
                "exit_code": 0,
                "result_available": True,
                "fingerprint": source.fingerprint,
                "reused_from": source.reused_from or source.id,
                **fields,
            },
        )
        store.create(record, files, prepare)
    return record


def requeue(store: JobStore, job_id: str, queue: str) -> None:
    """Send the message of a job already queued again (resume, the reaper); QueueUnavailable
    fails the job when the broker is away."""
    try:
        send(job_id, queue)
    except Exception as exc:
        reason = f"could not be queued: {exc}"
        store.update(job_id, lambda r: fail(r, reason))
        raise QueueUnavailable(str(exc)) from exc


# The transitions the API asks for, each under the job's lock, then what Redis must know.


def _flag_ttl(s: Settings) -> float:
    """How long a stop or cancel flag lives: past any run the service lets start."""
    return s.max_wall_time + s.wall_time_slack + s.lease_ttl


def resume_job(store: JobStore, coord: Coordination, s: Settings, job_id: str) -> JobRecord:
    """resume, and the job's message sent again."""
    folder = store.folder(job_id)
    record = store.update(job_id, lambda r: resume(r, (folder / CHECKPOINT).is_file()))
    coord.clear_stop(job_id)  # a stop asked for an earlier attempt is not this one's
    requeue(store, job_id, s.queue)
    return record


def stop_job(store: JobStore, coord: Coordination, s: Settings, job_id: str) -> JobRecord:
    """stop; a running job's worker is asked, through Redis, to stop its solver."""
    record = store.update(job_id, stop)
    if record.status == "running":
        coord.request_stop(job_id, _flag_ttl(s))
    return record


def cancel_job(
    store: JobStore, coord: Coordination, s: Settings, job_id: str
) -> tuple[str, JobRecord]:
    """cancel; returns the status the job was in, and the record."""
    seen: dict[str, str] = {}

    def change(record: JobRecord) -> None:
        seen["status"] = record.status
        cancel(record)

    record = store.update(job_id, change)
    coord.request_cancel(job_id, _flag_ttl(s))
    return seen["status"], record
