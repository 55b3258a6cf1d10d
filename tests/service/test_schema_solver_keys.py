"""The pydantic schema and the solver's key table are one set of keys (DESIGN.md principle 1):
every key of `lbdem -keys` (solver/src/case/keys.c) is a field of service/lbdem/schema.py with
the same type, the same limits, and where the schema's help states a default, the same default;
and the schema has no key the table lacks."""

from __future__ import annotations

import json
import os
import re
import subprocess
import typing
from pathlib import Path

import annotated_types as at
import pytest
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from lbdem import schema

REPO = Path(__file__).resolve().parents[2]
SOLVER = REPO / "solver" / "build" / "lbdem"
ENV = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
pytestmark = pytest.mark.skipif(not SOLVER.exists(), reason="solver/build/lbdem is missing")

#: Where the two differ on purpose, and why.
REQUIRED_IN_THE_SOLVER_ONLY = {
    # required in the scenes that read them; the schema leaves them to -check, which names the scene
    "particles.density": "with particles; the schema's particles block is optional as a whole",
    "particles.volume_fraction": "without positions, which the schema cannot tell field by field",
    "particles.psd.type": "the discriminator of the schema's union",
    "particles.psd.radius": "species and monodisperse only",
    "particles.psd.moments": "moments only",
    "particles.contact.young_modulus": "with particles; the schema's contact block is optional",
    "dem.dt": "required in a dry scene, refused with a fluid: the scene decides",
}
#: Limits the schema leaves to the solver's -check, whose refusal says why (the physics).
LIMITS_IN_THE_SOLVER_ONLY = {
    "lattice.tau": "above 0.5: the check names the BGK limit (test_service_bad_input)",
}
#: The service names every job, so its schema asks for a name the solver takes from the file name.
REQUIRED_IN_THE_SCHEMA_ONLY = {"name"}
#: The table's types as the schema's.
TYPES = {
    "real": {float},
    "int": {int},
    "bool": {bool},
    "string": {str},
    "real list": {list},
}


def models_in(annotation: object) -> list[type[BaseModel]]:
    """The models inside a field's type, through Optional, unions and Annotated."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in models_in(arg)]


def leaves(model: type[BaseModel], prefix: str = "") -> dict[str, list[FieldInfo]]:
    """Every leaf field by its dotted key (a key of several models of a union has several)."""
    out: dict[str, list[FieldInfo]] = {}
    for name, field in model.model_fields.items():
        subs = models_in(field.annotation)
        if not subs:
            out.setdefault(prefix + name, []).append(field)
        for sub in subs:
            for key, fields in leaves(sub, prefix + name + ".").items():
                out.setdefault(key, []).extend(fields)
    return out


def parts(annotation: object) -> tuple[set[type], set[str], list[object]]:
    """The plain types, the Literal names and the limit metadata inside a field's type."""
    types: set[type] = set()
    names: set[str] = set()
    limits: list[object] = []
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        base, *meta = typing.get_args(annotation)
        limits += [m for m in meta if isinstance(m, (at.Gt, at.Ge, at.Lt, at.Le))]
        limits += [m for f in meta if isinstance(f, FieldInfo) for m in f.metadata]
        t, n, lim = parts(base)
        return types | t, names | n, limits + lim
    if origin is typing.Literal:
        return types, set(typing.get_args(annotation)), limits
    if origin is list:
        return {list}, names, limits
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        for arg in typing.get_args(annotation):
            t, n, lim = parts(arg)
            types, names, limits = types | t, names | n, limits + lim
        return types, names, limits
    if annotation is type(None):
        return types, names, limits
    return {annotation}, names, limits


def bounds(field: FieldInfo, is_int: bool) -> tuple[object, bool, object, bool]:
    """(min, exclusive, max, exclusive) of a field, ints' > n read as >= n + 1."""
    _, _, limits = parts(field.annotation)
    limits += [m for m in field.metadata if isinstance(m, (at.Gt, at.Ge, at.Lt, at.Le))]
    lo = hi = None
    lo_x = hi_x = False
    for m in limits:
        if isinstance(m, at.Gt):
            lo, lo_x = (m.gt + 1, False) if is_int else (m.gt, True)
        elif isinstance(m, at.Ge):
            lo, lo_x = m.ge, False
        elif isinstance(m, at.Lt):
            hi, hi_x = (m.lt - 1, False) if is_int else (m.lt, True)
        elif isinstance(m, at.Le):
            hi, hi_x = m.le, False
    return lo, lo_x, hi, hi_x


@pytest.fixture(scope="module")
def table() -> dict[str, dict]:
    out = subprocess.run(
        [str(SOLVER), "-keys"], env=ENV, capture_output=True, text=True, timeout=60, check=True
    ).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert len(rows) > 50
    return {k["key"]: k for k in rows}


def test_every_key_of_the_table_is_in_the_schema(table):
    missing = set(table) - set(leaves(schema.Case))
    assert not missing, f"keys the solver reads but the schema refuses: {sorted(missing)}"


def test_the_schema_has_no_key_the_table_lacks(table):
    """The schema accepts nothing the solver would call unknown."""
    unread = set(leaves(schema.Case)) - set(table)
    assert not unread, f"schema keys the solver does not read: {sorted(unread)}"


def test_types_and_names_agree(table):
    wrong = []
    for key, fields in leaves(schema.Case).items():
        row = table[key]
        names = set().union(*(parts(f.annotation)[1] for f in fields))  # over a union's models
        types = set().union(*(parts(f.annotation)[0] for f in fields))
        if names != set(row["choices"]):  # a choice's names; dem.substeps' auto; the radius's
            wrong.append((key, sorted(names), row["choices"]))
        want = set() if row["type"] == "choice" else TYPES[row["type"]]
        if key == "particles.psd.radius":  # species: a list; monodisperse: one radius
            want = {list, float}
        if types != want:
            wrong.append((key, types, want))
    assert not wrong


def test_limits_agree(table):
    wrong = []
    for key, fields in leaves(schema.Case).items():
        row = table[key]
        if row["type"] not in ("real", "int") or key in LIMITS_IN_THE_SOLVER_ONLY:
            continue
        want = (row["min"], row["min_exclusive"], row["max"], row["max_exclusive"])
        if row["type"] == "int" and row["min"] is not None and row["min_exclusive"]:
            want = (row["min"] + 1, False, row["max"], row["max_exclusive"])
        for field in fields:
            if bounds(field, row["type"] == "int") != want:
                wrong.append((key, bounds(field, row["type"] == "int"), want))
    assert not wrong


def test_required_and_defaults_agree(table):
    wrong = []
    for key, fields in leaves(schema.Case).items():
        row = table[key]
        for field in fields:
            if (
                row["required"]
                and key not in REQUIRED_IN_THE_SOLVER_ONLY
                and not field.is_required()
            ):
                wrong.append(f"{key}: the solver requires it")
            if (
                not row["required"]
                and key not in REQUIRED_IN_THE_SCHEMA_ONLY
                and field.is_required()
            ):
                wrong.append(f"{key}: the solver has a default")
            stated = re.search(r"\(default ([-+0-9.e]+)", field.description or "")
            if stated and float(stated.group(1)) != row["default"]:
                wrong.append(
                    f"{key}: default {stated.group(1)} in the schema, {row['default']} in the table"
                )
    assert not wrong
