"""Annotated dependencies: settings, the job store, Redis, the API key, a job, a submission."""

from __future__ import annotations

import hashlib
import hmac
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Query, Request, Security
from fastapi.concurrency import run_in_threadpool
from fastapi.security import APIKeyHeader
from pydantic import ValidationError

from ..config import Settings, settings
from ..jobs import Coordination, JobRecord, JobStore
from ..schema import Case, CaseError, CheckReport, JobCreate, load_yaml, validate_case
from ..solver import SolverError, check_case

API_KEY_HEADER = "X-API-Key"
YAML_TYPES = frozenset({"application/yaml", "application/x-yaml", "text/yaml", "text/x-yaml"})


def get_settings() -> Settings:
    """The settings the app runs with (tests override this dependency)."""
    return settings


SettingsDep = Annotated[Settings, Depends(get_settings)]


@lru_cache(maxsize=8)
def _store(data_dir: Path) -> JobStore:
    return JobStore(data_dir)


@lru_cache(maxsize=8)
def _coord(url: str) -> Coordination:
    return Coordination(url)


def get_store(s: SettingsDep) -> JobStore:
    """The job store under LBDEM_DATA_DIR."""
    return _store(Path(s.data_dir))


def get_coord(s: SettingsDep) -> Coordination:
    """Redis: leases, cancel flags, order of submission."""
    return _coord(s.redis_url)


StoreDep = Annotated[JobStore, Depends(get_store)]
CoordDep = Annotated[Coordination, Depends(get_coord)]

_api_key_header = APIKeyHeader(name=API_KEY_HEADER, auto_error=False)


def get_owner(s: SettingsDep, key: Annotated[str | None, Security(_api_key_header)] = None) -> str:
    """Who is asking: a digest of their API key, or 'anonymous' when no keys are configured."""
    keys = s.api_key_set
    if not keys:
        return "anonymous"
    if not key:
        raise HTTPException(
            status_code=401,
            detail=f"missing API key: send it in the {API_KEY_HEADER} header",
            headers={"WWW-Authenticate": API_KEY_HEADER},
        )
    valid = False
    for candidate in keys:  # compare with every key, in constant time each
        valid |= hmac.compare_digest(key.encode(), candidate.encode())
    if not valid:
        raise HTTPException(status_code=403, detail="invalid API key")
    return hashlib.sha256(key.encode()).hexdigest()[:32]


OwnerDep = Annotated[str, Depends(get_owner)]


def get_job(job_id: str, store: StoreDep, owner: OwnerDep) -> JobRecord:
    """The job, if it exists and belongs to the caller (another key's job is not found)."""
    try:
        store.folder(job_id)
    except ValueError:
        raise HTTPException(status_code=404, detail="Job not found") from None
    record = store.get(job_id)
    if record is None or record.owner != owner:
        raise HTTPException(status_code=404, detail="Job not found")
    return record


JobDep = Annotated[JobRecord, Depends(get_job)]


@dataclass
class Submission:
    """A case that passed the schema, the service's limits and the solver's -check."""

    case: Case
    case_yaml: str
    ranks: int
    report: CheckReport


def _unprocessable(errors: list[dict[str, Any]]) -> HTTPException:
    return HTTPException(status_code=422, detail=errors)


def _error(loc: list[str | int], msg: str, kind: str) -> dict[str, Any]:
    return {"loc": loc, "msg": msg, "type": kind}


async def _read_case(request: Request, ranks: int | None) -> tuple[Case, int]:
    """The case and rank count from a JSON body or a raw YAML body."""
    body = await request.body()
    media = request.headers.get("content-type", "application/json").split(";")[0].strip().lower()
    if media in YAML_TYPES:
        try:
            text = body.decode("utf-8")
        except UnicodeDecodeError:
            raise HTTPException(status_code=400, detail="the YAML body is not UTF-8") from None
        try:
            data = load_yaml(text, loc=("body",))
        except CaseError as exc:
            raise HTTPException(status_code=400, detail=exc.errors) from None
        return validate_case(data, loc=("body",)), ranks or 1
    if media != "application/json":
        raise HTTPException(
            status_code=415,
            detail=f"unsupported content type {media!r}: send application/json or application/yaml",
        )
    try:
        data = json.loads(body)
    except (ValueError, UnicodeDecodeError) as exc:
        raise HTTPException(status_code=400, detail=f"malformed JSON: {exc}") from None
    if not isinstance(data, dict):
        raise _unprocessable([_error(["body"], "the body must be a JSON object", "dict_type")])
    if ranks is not None:
        data.setdefault("ranks", ranks)
    try:
        create = JobCreate.model_validate(data)
    except ValidationError as exc:
        raise _unprocessable(_locate(exc, ("body",))) from None
    if create.case_yaml is not None:
        raw = load_yaml(create.case_yaml, loc=("body", "case_yaml"))
        return validate_case(raw, loc=("body", "case_yaml")), create.ranks
    return validate_case(create.case, loc=("body", "case")), create.ranks


def _locate(exc: ValidationError, prefix: tuple[str, ...]) -> list[dict[str, Any]]:
    return [
        _error([*prefix, *e["loc"]], e["msg"], e["type"])
        for e in exc.errors(include_url=False, include_context=False)
    ]


def server_side_case(case: Case, s: Settings) -> Case:
    """The case as the service runs it: file names are the server's, the wall time limited."""
    data = case.model_dump(mode="json", exclude_unset=True)
    output = data.get("output") or {}
    output.pop("file", None)
    output.pop("checkpoint_file", None)
    if output:
        data["output"] = output
    else:
        data.pop("output", None)
    data["run"].setdefault("max_wall_time", s.max_wall_time)
    return Case.model_validate(data)


def _limits_before_check(case: Case, ranks: int, s: Settings) -> list[dict[str, Any]]:
    errors = []
    if ranks > s.max_ranks:
        errors.append(
            _error(
                ["body", "ranks"], f"ranks = {ranks} exceeds the limit of {s.max_ranks}", "limit"
            )
        )
    if case.nodes() > s.max_nodes:
        errors.append(
            _error(
                ["body", "case", "domain"],
                f"{case.nodes()} lattice nodes exceed the limit of {s.max_nodes}",
                "limit",
            )
        )
    wall = case.run.max_wall_time
    if wall is not None and wall > s.max_wall_time:
        errors.append(
            _error(
                ["body", "case", "run", "max_wall_time"],
                f"run.max_wall_time = {wall:g} s exceeds the limit of {s.max_wall_time:g} s",
                "limit",
            )
        )
    if case.run.steps is not None and case.run.steps > s.max_steps:
        errors.append(
            _error(
                ["body", "case", "run", "steps"],
                f"run.steps = {case.run.steps} exceeds the limit of {s.max_steps}",
                "limit",
            )
        )
    return errors


def _limits_after_check(report: CheckReport, s: Settings) -> list[dict[str, Any]]:
    errors = []
    lat = report.lattice
    try:
        nodes = int(lat.get("nx", 0)) * int(lat.get("ny", 0)) * int(lat.get("nz", 0))
    except (TypeError, ValueError):
        nodes = 0
    if nodes > s.max_nodes:
        errors.append(
            _error(
                ["body", "case"],
                f"{nodes} lattice nodes exceed the limit of {s.max_nodes}",
                "limit",
            )
        )
    if report.steps is not None and report.steps > s.max_steps:
        errors.append(
            _error(
                ["body", "case", "run"],
                f"the run needs {report.steps} steps, above the limit of {s.max_steps}",
                "limit",
            )
        )
    if report.memory_bytes is not None and report.memory_bytes > s.max_memory_bytes:
        errors.append(
            _error(
                ["body", "case"],
                f"the run needs {report.memory_bytes} bytes of memory, "
                f"above the limit of {s.max_memory_bytes}",
                "limit",
            )
        )
    return errors


async def get_submission(
    request: Request,
    s: SettingsDep,
    _owner: OwnerDep,
    ranks: Annotated[int | None, Query(ge=1, description="ranks, for a raw YAML body")] = None,
) -> Submission:
    """Read the body, validate the case, apply the limits, and ask the solver (-check)."""
    try:
        case, nranks = await _read_case(request, ranks)
    except CaseError as exc:
        raise _unprocessable(exc.errors) from None
    errors = _limits_before_check(case, nranks, s)
    if errors:
        raise _unprocessable(errors)
    case = server_side_case(case, s)
    text = case.to_yaml()
    try:
        report = await run_in_threadpool(check_case, s, text, nranks)
    except SolverError as exc:
        raise HTTPException(status_code=503, detail=f"the solver is unavailable: {exc}") from None
    if not report.ok:
        raise _unprocessable(
            [_error(["body", "case"], msg, "solver_refused") for msg in report.errors]
            or [_error(["body", "case"], "the solver refused the case", "solver_refused")]
        )
    errors = _limits_after_check(report, s)
    if errors:
        raise _unprocessable(errors)
    return Submission(case=case, case_yaml=text, ranks=nranks, report=report)


SubmissionDep = Annotated[Submission, Depends(get_submission)]
