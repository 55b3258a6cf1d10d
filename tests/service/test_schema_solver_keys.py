"""The pydantic schema and the solver read the same keys (one schema, DESIGN.md principle 1):
every key the solver's case reader asks for is a field of the schema."""

from __future__ import annotations

import re
import typing
from pathlib import Path

from pydantic import BaseModel

from lbdem import schema

REPO = Path(__file__).resolve().parents[2]


def models_in(annotation: object) -> list[type[BaseModel]]:
    """The models inside a field's type, through Optional, unions and Annotated."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in models_in(arg)]


def schema_keys(model: type[BaseModel], prefix: str = "") -> set[str]:
    keys: set[str] = set()
    for name, field in model.model_fields.items():
        keys.add(prefix + name)
        for sub in models_in(field.annotation):
            keys |= schema_keys(sub, prefix + name + ".")
    return keys


def test_every_key_the_solver_reads_is_in_the_schema():
    source = (REPO / "solver" / "src" / "case" / "case.c").read_text()
    solver = set(
        re.findall(
            r'"((?:domain|lattice|fluid|walls|particles|dem|run|output|stability)\.[a-z_.]+)"',
            source,
        )
    )
    solver.discard("stability.h")
    assert len(solver) > 40
    missing = solver - schema_keys(schema.Case)
    assert not missing, f"keys the solver reads but the schema refuses: {sorted(missing)}"


def test_every_schema_key_is_one_the_solver_reads():
    """The other way round: the schema accepts nothing the solver would call unknown."""
    source = (REPO / "solver" / "src" / "case" / "case.c").read_text()
    keys = schema_keys(schema.Case)
    leaves = {k for k in keys if not any(other.startswith(k + ".") for other in keys)}
    unread = {k for k in leaves - {"name"} if f'"{k}"' not in source}
    assert not unread, f"schema keys the solver does not read: {sorted(unread)}"
