"""/jobs: submit, list, show, its case and check report, download, series, plots, log,
stop, resume, fork, cancel."""

from __future__ import annotations

import math
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, HTTPException, Query, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, PlainTextResponse

from ... import forks
from ... import jobs as job_states
from ...config import Settings
from ...jobs import CASE, CHECK, CHECKPOINT, LOG, RESULT, Coordination, JobRecord, JobStore
from ...plots import PlotUnavailable, figure, png
from ...results import read_profiles, read_series
from ...schema import (
    TERMINAL,
    CaseError,
    CheckReport,
    ForkChild,
    ForkOrigin,
    JobCreate,
    JobPublic,
    JobsPublic,
    JobStatus,
    Progress,
    load_yaml,
    safe_name,
    validate_case,
)
from ..deps import CoordDep, JobDep, OwnerDep, SettingsDep, StoreDep, SubmissionDep
from ..submission import Submission, checked

router = APIRouter(prefix="/jobs", tags=["jobs"])


def _body_schemas() -> dict[str, Any]:
    """JobCreate's JSON schema and those of the case and its sections, by name, for the
    OpenAPI document's components (create_app adds them): /docs then shows every key of the
    case with its meaning, unit and limits, from the one schema that validates it."""
    body = JobCreate.model_json_schema(ref_template="#/components/schemas/{model}")
    return {**body.pop("$defs", {}), "JobCreate": body}


BODY_SCHEMAS: dict[str, Any] = _body_schemas()
_BODY_DOC: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": {"$ref": "#/components/schemas/JobCreate"}},
            "application/yaml": {
                "schema": {"type": "string", "description": "a case file; ranks in ?ranks="}
            },
        },
    }
}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")


@router.post("", status_code=201, response_model=JobPublic, openapi_extra=_BODY_DOC)
def create_job(
    *,
    response: Response,
    submission: SubmissionDep,
    store: StoreDep,
    coord: CoordDep,
    owner: OwnerDep,
    s: SettingsDep,
) -> JobPublic:
    """Queue a case that passed the schema, the limits and the solver's -check."""
    record = queue_job(submission, store, coord, owner, s)
    response.headers["Location"] = f"/jobs/{record.id}"
    return record.public()


def queue_job(
    submission: Submission,
    store: JobStore,
    coord: Coordination,
    owner: str,
    s: Settings,
    study: str | None = None,
    forked_from: ForkOrigin | None = None,
    prepare: Callable[[Path], None] | None = None,
) -> JobRecord:
    """A checked case's job, through the one enqueue (jobs.enqueue; 503 when the queue is
    away). ``prepare`` puts more files in the folder before the record is written (a fork's)."""
    fields = {
        "name": submission.case.name,
        "ranks": submission.ranks,
        "modules": submission.report.modules,
        "owner": owner,
        "study": study,
        "forked_from": forked_from,
        "progress": Progress(steps=submission.report.steps or 0),
    }
    files = {
        CASE: submission.case_yaml.encode(),
        CHECK: submission.report.model_dump_json(indent=1).encode(),
    }
    return job_states.enqueue(store, coord, s.queue, fields, files, prepare)


@router.get("", response_model=JobsPublic)
def list_jobs(
    store: StoreDep,
    owner: OwnerDep,
    status: JobStatus | None = None,
    offset: Annotated[int, Query(ge=0)] = 0,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> JobsPublic:
    """The caller's jobs in order of submission, optionally of one status."""
    mine = [r for r in store.all() if r.owner == owner and (status is None or r.status == status)]
    return JobsPublic(data=[r.public() for r in mine[offset : offset + limit]], count=len(mine))


@router.get("/{job_id}", response_model=JobPublic)
def get_job(job: JobDep) -> JobPublic:
    """One job: state, progress, timestamps, message."""
    return job.public()


@router.get(
    "/{job_id}/case",
    response_class=PlainTextResponse,
    responses={200: {"content": {"application/yaml": {}}}},
)
def get_case(job: JobDep, store: StoreDep) -> PlainTextResponse:
    """The case as the solver runs it (YAML)."""
    path = store.folder(job.id) / CASE
    if not path.exists():
        raise HTTPException(status_code=404, detail="the job has no case file")
    return PlainTextResponse(path.read_text(), media_type="application/yaml")


@router.get("/{job_id}/check", response_model=CheckReport)
def get_check(job: JobDep, store: StoreDep) -> CheckReport:
    """The solver's -check report of the case, taken when the job was submitted."""
    path = store.folder(job.id) / CHECK
    if not path.exists():
        raise HTTPException(status_code=404, detail="the job has no check report")
    return CheckReport.model_validate_json(path.read_bytes())


def _result_path(job: JobRecord, store: JobStore, *, whole: bool) -> str:
    path = store.folder(job.id) / RESULT
    if job.status == "queued":
        raise HTTPException(status_code=409, detail="the job is queued: no result yet")
    if whole and job.status == "running":
        raise HTTPException(
            status_code=409,
            detail="the job is running: the result is not complete yet "
            "(its series can be read while it grows)",
        )
    if not path.exists():
        if job.status in TERMINAL:
            raise HTTPException(status_code=404, detail=f"the job ({job.status}) left no result")
        raise HTTPException(status_code=409, detail="the job has not written its result yet")
    return str(path)


@router.get(
    "/{job_id}/result",
    response_class=FileResponse,
    responses={200: {"content": {"application/x-hdf5": {}}}},
)
def get_result(job: JobDep, store: StoreDep) -> FileResponse:
    """The HDF5 result file of a job that has ended."""
    path = _result_path(job, store, whole=True)
    return FileResponse(
        path,
        media_type="application/x-hdf5",
        filename=f"{safe_name(job.name)}-{job.id[:8]}.h5",
    )


def _jsonable(array: np.ndarray) -> Any:
    values = array.tolist()

    def clean(v: Any) -> Any:
        if isinstance(v, list):
            return [clean(x) for x in v]
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    return clean(values)


@router.get("/{job_id}/series")
async def get_series(
    job: JobDep,
    store: StoreDep,
    names: Annotated[str | None, Query(description="comma-separated series names")] = None,
) -> dict[str, Any]:
    """The time series as JSON (NaN and Inf as null); readable while the job runs."""
    path = _result_path(job, store, whole=False)
    wanted = [n.strip() for n in names.split(",") if n.strip()] if names else None
    series, units = await run_in_threadpool(read_series, path, wanted)
    if wanted:
        missing = sorted(set(wanted) - set(series))
        if missing:
            raise HTTPException(status_code=404, detail=f"no such series: {', '.join(missing)}")
    rows = len(next(iter(series.values()))) if series else 0
    return {
        "rows": rows,
        "units": units,
        "series": {n: _jsonable(a) for n, a in series.items()},
    }


@router.get("/{job_id}/profiles")
async def get_profiles(job: JobDep, store: StoreDep) -> dict[str, Any]:
    """The profiles across the channel (y, step, velocity, ...) as JSON."""
    path = _result_path(job, store, whole=False)
    profiles = await run_in_threadpool(read_profiles, path)
    return {"profiles": {n: _jsonable(a) for n, a in profiles.items()}}


@router.get(
    "/{job_id}/plots/{name}.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
async def get_plot(job: JobDep, store: StoreDep, name: str) -> Response:
    """A plot as PNG: a view of the paper (plots.VIEWS, plots.ALIASES) or any series."""
    if not _NAME.match(name):
        raise HTTPException(status_code=404, detail="no such plot")
    path = _result_path(job, store, whole=False)
    try:
        data = await run_in_threadpool(lambda: png(figure(path, name)))
    except PlotUnavailable as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
    return Response(content=data, media_type="image/png")


@router.get("/{job_id}/log", response_class=PlainTextResponse)
def get_log(
    job: JobDep,
    store: StoreDep,
    tail: Annotated[int | None, Query(ge=1, le=10_000_000, description="last bytes")] = None,
) -> PlainTextResponse:
    """The solver's output (stdout and stderr) of every attempt."""
    path = store.folder(job.id) / LOG
    if not path.exists():
        return PlainTextResponse("")
    with open(path, "rb") as f:
        if tail is not None:
            f.seek(max(0, path.stat().st_size - tail))
        return PlainTextResponse(f.read().decode(errors="replace"))


@router.post("/{job_id}/resume", status_code=202, response_model=JobPublic)
def resume_job(job: JobDep, store: StoreDep, coord: CoordDep, s: SettingsDep) -> JobPublic:
    """Queue a stopped job again: it goes on from its checkpoint, in the same result file."""
    return job_states.resume_job(store, coord, s, job.id).public()


@router.post("/{job_id}/stop", status_code=202, response_model=JobPublic)
def stop_job(job: JobDep, store: StoreDep, coord: CoordDep, s: SettingsDep) -> JobPublic:
    """Stop a queued job (it becomes stopped at once) or a running one (its solver writes a
    checkpoint and ends, exit 4): either can be resumed. 409 for a job that has ended."""
    return job_states.stop_job(store, coord, s, job.id).public()


@router.delete(
    "/{job_id}",
    status_code=204,
    responses={200: {"model": JobPublic}, 202: {"model": JobPublic}},
)
def delete_job(job: JobDep, store: StoreDep, coord: CoordDep, s: SettingsDep) -> Response:
    """Cancel a queued (200) or running (202) job; remove a job that has ended (204)."""
    if job.status in TERMINAL:
        store.remove(job.id)
        return Response(status_code=204)
    seen, record = job_states.cancel_job(store, coord, s, job.id)
    code = 202 if seen == "running" else 200
    return Response(
        content=record.public().model_dump_json(), status_code=code, media_type="application/json"
    )


@router.get("/{job_id}/checkpoints")
def list_checkpoints(job: JobDep, store: StoreDep, s: SettingsDep) -> dict[str, Any]:
    """The checkpoint steps a fork of this job may start from (POST /jobs/{id}/fork)."""
    return {
        "steps": list(forks.checkpoints(store.folder(job.id))),
        "keep_checkpoints": s.keep_checkpoints,
    }


def _fork_error(loc: list[str | int], msg: str) -> HTTPException:
    return HTTPException(status_code=422, detail=[{"loc": loc, "msg": msg, "type": "fork"}])


def _fork_step(job: JobRecord, found: dict[int, Path], step: int | None, s: Settings) -> int:
    """The step asked for, if the job has a checkpoint there (422 otherwise)."""
    kept = (
        f"the worker keeps the latest {s.keep_checkpoints} (LBDEM_KEEP_CHECKPOINTS) of those "
        "the solver writes every output.checkpoint_interval steps and when it is stopped"
    )
    if not found:
        raise _fork_error(["body", "step"], f"job {job.id} has no checkpoint to fork from; {kept}")
    if step is None:
        return max(found)
    if step not in found:
        steps = ", ".join(map(str, found))
        msg = (
            f"step = {step}: job {job.id} has no checkpoint there; "
            f"it has ones at steps {steps} ({kept})"
        )
        raise _fork_error(["body", "step"], msg)
    return step


def _ends_after(case: Any, step: int) -> None:
    """A child whose run.steps is not past the fork's step would run nothing (422)."""
    steps = case.run.steps
    if steps is not None and steps <= step:
        msg = f"run.steps = {steps} is not past the fork's step {step}: the child would run nothing"
        raise _fork_error(["body", "changes", "run.steps"], msg)


@router.post("/{job_id}/fork", status_code=201, response_model=JobPublic)
async def fork_job(
    body: forks.ForkCreate,
    job: JobDep,
    response: Response,
    store: StoreDep,
    coord: CoordDep,
    owner: OwnerDep,
    s: SettingsDep,
) -> JobPublic:
    """Start a child job from this job's checkpoint at ``step``, with the keys in ``changes``
    changed (only the run's length: the solver's -restart refuses a checkpoint of other
    physics). With no change the child is bitwise this job's continuation. The lineage is in
    both records (``forked_from``, ``forks``) and in the child's result's root attributes."""
    job_states.forkable(job)
    refused = [(key, why) for key in body.changes if (why := forks.refusal(key)) is not None]
    if refused:
        raise HTTPException(
            status_code=422,
            detail=[
                {
                    "loc": ["body", "changes", key],
                    "msg": f"{key} = {body.changes[key]!r}: a fork cannot change it: {why}; "
                    f"it can change {', '.join(forks.FORKABLE)}",
                    "type": "fork",
                }
                for key, why in refused
            ],
        )
    folder = store.folder(job.id)
    found = forks.checkpoints(folder)
    step = _fork_step(job, found, body.step, s)
    if not (folder / RESULT).is_file():
        raise HTTPException(status_code=409, detail=f"job {job.id} left no result file to continue")
    parent = load_yaml((folder / CASE).read_text(), loc=("case",))
    try:
        case = validate_case(forks.changed_case(parent, body.changes), loc=("body", "changes"))
    except CaseError as exc:
        raise HTTPException(status_code=422, detail=exc.errors) from None
    _ends_after(case, step)
    submission = await checked(case, body.ranks or job.ranks, s)
    checkpoint, result = found[step], folder / RESULT

    def prepare(child: Path) -> None:
        """The parent's result (the solver drops its rows after the step) and checkpoint."""
        shutil.copy2(result, child / RESULT)
        try:
            os.link(checkpoint, child / CHECKPOINT)  # read only: the solver replaces it by a rename
        except OSError:
            shutil.copy2(checkpoint, child / CHECKPOINT)

    def fork() -> JobRecord:
        origin = ForkOrigin(job=job.id, step=step)
        record = queue_job(submission, store, coord, owner, s, forked_from=origin, prepare=prepare)
        store.update(job.id, lambda r: r.forks.append(ForkChild(job=record.id, step=step)))
        return record

    record = await run_in_threadpool(fork)
    response.headers["Location"] = f"/jobs/{record.id}"
    return record.public()
