"""/studies: check and submit a study, list and show studies, stop, resume and cancel their
members, and the aggregate over seeds (lbdem.studies).

Members are ordinary jobs (GET /jobs lists them); a member whose case, solver version and
build equal a completed job's of the same key is answered from that job's result: its job is
made completed at once, with ``reused_from`` naming that job and the result file linked, not
run or copied (lbdem.reuse).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections import Counter
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse

from ... import jobs as job_states
from ...jobs import (
    CASE,
    CHECK,
    RESULT,
    Coordination,
    IllegalTransition,
    JobRecord,
    JobStore,
    QueueUnavailable,
    now,
)
from ...plots import PlotUnavailable, png
from ...reuse import fingerprint
from ...schema import CaseError, load_yaml, read_case_file, safe_name
from ...solver import SolverError, version_info
from ...studies import (
    STUDY_RESULT,
    Member,
    StudiesView,
    StudyCheck,
    StudyError,
    StudyMember,
    StudyMemberView,
    StudyProgress,
    StudyRecord,
    StudySpec,
    StudyStore,
    StudyView,
    aggregate,
    check_study,
    parse_study,
    study_progress,
    study_state,
    study_yaml_text,
)
from ...study_plots import STUDY_VIEWS, study_figure
from ..deps import CoordDep, OwnerDep, SettingsDep, StoreDep, owned
from ..submission import YAML_TYPES, Submission
from . import jobs as job_routes
from .cases import bundled_cases

router = APIRouter(prefix="/studies", tags=["studies"])


def _study_schemas() -> dict[str, Any]:
    """StudySpec's JSON schema and its parts', by name, for the OpenAPI document's components."""
    body = StudySpec.model_json_schema(ref_template="#/components/schemas/{model}")
    return {**body.pop("$defs", {}), "StudySpec": body}


BODY_SCHEMAS: dict[str, Any] = _study_schemas()
_BODY_DOC: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": {"$ref": "#/components/schemas/StudySpec"}},
            "application/yaml": {"schema": {"type": "string", "description": "a study file"}},
        },
    }
}


@lru_cache(maxsize=8)
def _studies(data_dir: Path) -> StudyStore:
    return StudyStore(data_dir)


def get_studies(s: SettingsDep) -> StudyStore:
    """The study store under LBDEM_DATA_DIR."""
    return _studies(Path(s.data_dir))


StudiesDep = Annotated[StudyStore, Depends(get_studies)]


def get_study(study_id: str, studies: StudiesDep, owner: OwnerDep) -> StudyRecord:
    """The study, if it exists and belongs to the caller (another key's study is not found)."""
    record: StudyRecord = owned(studies, study_id, owner, "Study")
    return record


StudyDep = Annotated[StudyRecord, Depends(get_study)]


async def _read_spec(request: Request) -> StudySpec:
    """The study from a JSON body or a YAML body (a study file)."""
    body = await request.body()
    media = request.headers.get("content-type", "application/json").split(";")[0].strip().lower()
    try:
        if media in YAML_TYPES:
            data = load_yaml(body.decode("utf-8", errors="replace"), loc=("body",))
        elif media == "application/json":
            try:
                data = json.loads(body)
            except (ValueError, UnicodeDecodeError) as exc:
                raise HTTPException(status_code=400, detail=f"malformed JSON: {exc}") from None
        else:
            raise HTTPException(
                status_code=415,
                detail=f"unsupported content type {media!r}: send application/json or "
                "application/yaml",
            )
    except CaseError as exc:
        raise HTTPException(status_code=400, detail=exc.errors) from None
    try:
        return parse_study(data)
    except StudyError as exc:
        raise HTTPException(status_code=422, detail=exc.errors) from None


def _base(spec: StudySpec, s: SettingsDep) -> dict[str, Any]:
    """The base case's mapping: given inline, or a bundled case by name (GET /cases)."""
    if isinstance(spec.base, dict):
        return spec.base
    path = bundled_cases(s).get(spec.base.removesuffix(".yaml"))
    if path is None:
        msg = f"base = {spec.base!r} is not a bundled case (GET /cases lists them); give it inline"
        raise HTTPException(
            status_code=422, detail=[{"loc": ["body", "base"], "msg": msg, "type": "base"}]
        )
    data = load_yaml(path.read_text(), loc=("body", "base"))
    return data if isinstance(data, dict) else {}


async def _checked(request: Request, s: SettingsDep) -> tuple[StudySpec, StudyCheck, list[Member]]:
    spec = await _read_spec(request)
    base = _base(spec, s)
    try:
        check, members = await run_in_threadpool(check_study, spec, s, base)
    except StudyError as exc:
        raise HTTPException(status_code=422, detail=exc.errors) from None
    except SolverError as exc:
        raise HTTPException(status_code=503, detail=f"the solver is unavailable: {exc}") from None
    return spec, check, members


@router.post("/check", response_model=StudyCheck, openapi_extra=_BODY_DOC)
async def check(request: Request, s: SettingsDep, _owner: OwnerDep) -> StudyCheck:
    """Every member's -check report and the study's core-hours and memory; nothing runs."""
    _, report, _ = await _checked(request, s)
    return report


def _completed_by_fingerprint(store: JobStore, owner: str) -> dict[str, JobRecord]:
    """The caller's completed jobs with a result, by fingerprint (a job that ran preferred to
    one that reused it)."""
    found: dict[str, JobRecord] = {}
    for r in store.all():
        if r.owner != owner or r.status != "completed" or r.fingerprint is None:
            continue
        if not (store.folder(r.id) / RESULT).is_file():
            continue
        if r.fingerprint not in found or (found[r.fingerprint].reused_from and not r.reused_from):
            found[r.fingerprint] = r
    return found


def _link_or_copy(source: Path, target: Path) -> None:
    """The result, linked (no copy: the same bytes, the same inode), else copied."""
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def _reuse(
    member: Member,
    source: JobRecord,
    store: JobStore,
    coord: Coordination,
    owner: str,
    ranks: int,
    study_id: str,
) -> JobRecord:
    """A member's job answered from a completed job's result (jobs.reuse): no run."""
    assert member.report is not None
    fields = {"name": member.case.name, "ranks": ranks, "owner": owner, "study": study_id}
    files = {
        CASE: member.case_yaml.encode(),
        CHECK: member.report.model_dump_json(indent=1).encode(),
    }
    result = store.folder(source.id) / RESULT
    return job_states.reuse(
        store, coord, source, fields, files, lambda folder: _link_or_copy(result, folder / RESULT)
    )


@router.post("", status_code=201, response_model=StudyView, openapi_extra=_BODY_DOC)
async def create_study(
    request: Request,
    response: Response,
    s: SettingsDep,
    store: StoreDep,
    studies: StudiesDep,
    coord: CoordDep,
    owner: OwnerDep,
) -> StudyView:
    """Check every member, then queue each as a job, or answer it from a completed job's
    identical run (exact reuse). 422 names a refused member and its key; nothing is queued."""
    spec, report, members = await _checked(request, s)
    try:
        build = await run_in_threadpool(version_info, s)
    except SolverError as exc:
        raise HTTPException(status_code=503, detail=f"the solver is unavailable: {exc}") from None

    def submit() -> StudyRecord:
        study_id = store.new_id()
        done = _completed_by_fingerprint(store, owner)
        rows = []
        for m in members:
            assert m.report is not None
            source = done.get(fingerprint(m.case_yaml, build))
            if source is not None:
                job = _reuse(m, source, store, coord, owner, spec.ranks, study_id)
            else:
                submission = Submission(m.case, m.case_yaml, spec.ranks, m.report)
                job = job_routes.queue_job(submission, store, coord, owner, s, study=study_id)
            rows.append(
                StudyMember(
                    index=m.index,
                    point=m.point,
                    axes=m.axes,
                    seed=m.seed,
                    label=m.label,
                    job_id=job.id,
                    reused_from=job.reused_from,
                )
            )
        record = StudyRecord(
            id=study_id,
            seq=coord.next_seq(),
            name=spec.name,
            owner=owner,
            created_at=now(),
            ranks=spec.ranks,
            axes=[a.key for a in spec.axes],
            zip=spec.zip,
            seeds=spec.seed_list(),
            points=spec.points(),
            members=rows,
            core_hours=report.core_hours,
            memory_bytes_total=report.memory_bytes_total,
        )
        studies.create(record, study_yaml_text(spec))
        return record

    record = await run_in_threadpool(submit)
    response.headers["Location"] = f"/studies/{record.id}"
    return _view(record, store)


def _member_jobs(record: StudyRecord, store: JobStore) -> dict[str, JobRecord]:
    """The members' job records (a removed job's member is left out)."""
    return {m.job_id: job for m in record.members if (job := store.get(m.job_id)) is not None}


def _case_of(store: JobStore, job_id: str) -> Any:
    with contextlib.suppress(OSError, CaseError):
        return read_case_file((store.folder(job_id) / CASE).read_text())
    return None


def _view(record: StudyRecord, store: JobStore) -> StudyView:
    """The study as the API shows it: its members with their states, and its progress."""
    jobs = _member_jobs(record, store)
    members = []
    for m in record.members:
        job = jobs.get(m.job_id)
        members.append(
            StudyMemberView(
                **m.model_dump(),
                status=job.status if job is not None else "removed",
                message=job.message if job is not None else "its job was removed",
                fraction=job.progress.fraction if job is not None else 0.0,
                job_url=f"/jobs/{m.job_id}",
                result_url=f"/jobs/{m.job_id}/result",
            )
        )
    progress = study_progress(
        [(job, _case_of(store, job.id)) for m in record.members if (job := jobs.get(m.job_id))]
    )
    return StudyView(
        id=record.id,
        seq=record.seq,
        name=record.name,
        status=study_state([m.status for m in members]),
        created_at=record.created_at,
        ranks=record.ranks,
        axes=record.axes,
        zip=record.zip,
        seeds=record.seeds,
        points=[{"index": i, "axes": p} for i, p in enumerate(record.points)],
        counts=dict(Counter(m.status for m in members)),
        reused=sum(1 for m in record.members if m.reused_from),
        progress=StudyProgress(**progress),
        core_hours=record.core_hours,
        memory_bytes_total=record.memory_bytes_total,
        members=members,
        result_url=f"/studies/{record.id}/result",
    )


@router.get("", response_model=StudiesView)
def list_studies(studies: StudiesDep, store: StoreDep, owner: OwnerDep) -> StudiesView:
    """The caller's studies in order of submission."""
    data = [_view(r, store) for r in studies.all() if r.owner == owner]
    return StudiesView(data=data, count=len(data))


@router.get("/{study_id}", response_model=StudyView)
def get_study_view(study: StudyDep, store: StoreDep) -> StudyView:
    """One study: its members with their states, its progress summed across them."""
    return _view(study, store)


def _apply(study: StudyRecord, store: JobStore, applies: set[str], transition: Any) -> StudyView:
    """A job transition applied to each member in one of the states it applies to."""
    jobs = _member_jobs(study, store)
    applied = []
    for m in study.members:
        if m.job_id in jobs and jobs[m.job_id].status in applies:
            # the member moved on meanwhile, or (resume) the queue is away: it is failed
            with contextlib.suppress(IllegalTransition, QueueUnavailable):
                transition(m.job_id)
                applied.append(m.job_id)
    view = _view(study, store)
    view.applied = applied
    return view


@router.post("/{study_id}/stop", status_code=202, response_model=StudyView)
def stop_study(study: StudyDep, store: StoreDep, coord: CoordDep, s: SettingsDep) -> StudyView:
    """Stop every queued or running member (POST /jobs/{id}/stop on each): resumable."""
    return _apply(
        study, store, {"queued", "running"}, lambda j: job_states.stop_job(store, coord, s, j)
    )


@router.post("/{study_id}/resume", status_code=202, response_model=StudyView)
def resume_study(study: StudyDep, store: StoreDep, coord: CoordDep, s: SettingsDep) -> StudyView:
    """Queue every stopped member again (POST /jobs/{id}/resume on each)."""
    return _apply(study, store, {"stopped"}, lambda j: job_states.resume_job(store, coord, s, j))


@router.post("/{study_id}/cancel", status_code=202, response_model=StudyView)
def cancel_study(study: StudyDep, store: StoreDep, coord: CoordDep, s: SettingsDep) -> StudyView:
    """Cancel every queued or running member (what DELETE /jobs/{id} does to each)."""
    return _apply(
        study, store, {"queued", "running"}, lambda j: job_states.cancel_job(store, coord, s, j)
    )


async def _aggregated(study: StudyRecord, store: JobStore, studies: StudyStore) -> Path:
    """The aggregate of the members completed so far, written afresh; 409 while none has."""
    jobs = _member_jobs(study, store)
    results = {m.job_id: store.folder(m.job_id) / RESULT for m in study.members}
    urls = {m.job_id: f"/jobs/{m.job_id}/result" for m in study.members}
    out = studies.folder(study.id) / STUDY_RESULT
    try:
        await run_in_threadpool(aggregate, study, jobs, results, out, urls)
    except LookupError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    except ValueError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None
    return out


@router.get(
    "/{study_id}/result",
    response_class=FileResponse,
    responses={200: {"content": {"application/x-hdf5": {}}}},
)
async def get_study_result(study: StudyDep, store: StoreDep, studies: StudiesDep) -> FileResponse:
    """The aggregate HDF5: per axis point, the mean and 95% band over the members completed so
    far (its attributes say how many of how many); 409 while none has."""
    out = await _aggregated(study, store, studies)
    return FileResponse(
        out, media_type="application/x-hdf5", filename=f"{safe_name(study.name)}-{study.id[:8]}.h5"
    )


@router.get(
    "/{study_id}/plots/{name}.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}},
)
async def get_study_plot(
    name: str, study: StudyDep, store: StoreDep, studies: StudiesDep
) -> Response:
    """C, C_sigma or S against L/W over the members completed so far, a line and its 95% band
    per axis point (lbdem.study_plots); 404 for another name or S of one species, 409 while no
    member has completed."""
    if name not in STUDY_VIEWS:
        raise HTTPException(status_code=404, detail=f"{name}: a study's plots are "
                            + ", ".join(STUDY_VIEWS))  # fmt: skip
    out = await _aggregated(study, store, studies)
    try:
        fig = await run_in_threadpool(study_figure, out, name)
    except PlotUnavailable as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
    return Response(png(fig), media_type="image/png", headers={"Cache-Control": "no-store"})
