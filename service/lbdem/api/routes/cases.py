"""/cases: the bundled case files, and checking a case without queueing it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException

from ...schema import CaseError, CheckReport, read_case_file
from ..deps import SettingsDep, SubmissionDep
from .jobs import _BODY_DOC

router = APIRouter(prefix="/cases", tags=["cases"])


def _bundled(root: Path) -> dict[str, Path]:
    """Case files under the cases folder, by their path without '.yaml'."""
    if not root.is_dir():
        return {}
    return {
        p.relative_to(root).with_suffix("").as_posix(): p
        for p in sorted(root.rglob("*.yaml"))
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(root).parts)
    }


@router.get("")
def list_cases(s: SettingsDep) -> dict[str, Any]:
    """The bundled cases: name and the case's own name."""
    data = []
    for name, path in _bundled(Path(s.cases_dir)).items():
        try:
            title: str | None = read_case_file(path.read_text()).name
        except (CaseError, OSError):
            title = None
        data.append({"name": name, "case_name": title})
    return {"data": data, "count": len(data)}


@router.get("/{name:path}")
def get_case(name: str, s: SettingsDep) -> dict[str, Any]:
    """One bundled case: its YAML text and the parsed case."""
    path = _bundled(Path(s.cases_dir)).get(name)
    if path is None:
        raise HTTPException(status_code=404, detail="Case not found")
    text = path.read_text()
    try:
        case: dict[str, Any] | None = read_case_file(text).model_dump(
            mode="json", exclude_unset=True
        )
    except CaseError:
        case = None
    return {"name": name, "yaml": text, "case": case}


@router.post("/check", response_model=CheckReport, openapi_extra=_BODY_DOC)
def check(*, submission: SubmissionDep) -> CheckReport:
    """Validate a case (schema, limits, the solver's -check) without queueing it."""
    return submission.report
