"""The OpenAPI document types the case: every section and key of the schema, with its meaning,
its unit (the unit cases/README.md documents) and its limits, as /docs shows them."""

from __future__ import annotations

import re
from typing import Any

import pytest

from service_helpers import REPO


@pytest.fixture(scope="module")
def document() -> dict[str, Any]:
    from fastapi.testclient import TestClient

    from lbdem.api.main import create_app

    with TestClient(create_app()) as c:
        r = c.get("/openapi.json")
        assert r.status_code == 200
        return r.json()


def test_the_case_is_typed_with_units_and_bounds(document: dict[str, Any]) -> None:
    schemas = document["components"]["schemas"]
    body = document["paths"]["/jobs"]["post"]["requestBody"]["content"]["application/json"]
    assert body["schema"] == {"$ref": "#/components/schemas/JobCreate"}
    case = schemas["JobCreate"]["properties"]["case"]["anyOf"]
    assert {"$ref": "#/components/schemas/Case"} in case
    assert set(schemas["Case"]["properties"]) == {
        "name", "domain", "lattice", "fluid", "walls", "particles", "dem", "run", "output",
        "stability",
    }  # fmt: skip
    viscosity = schemas["Fluid"]["properties"]["viscosity"]
    assert viscosity["x-unit"] == "m^2/s" and viscosity["exclusiveMinimum"] == 0
    assert viscosity["description"] == "kinematic viscosity nu [m^2/s]"
    assert "viscosity" in schemas["Fluid"]["required"]
    fraction = schemas["Particles"]["properties"]["volume_fraction"]["anyOf"][0]
    assert fraction == {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}
    refs = {ref for s in document["paths"].values() for op in s.values() for ref in _refs(op)}
    assert all(ref.split("/")[-1] in schemas for ref in refs | set(_refs(schemas)))


def _refs(node: Any) -> list[str]:
    if isinstance(node, dict):
        own = [node["$ref"]] if "$ref" in node else []
        return own + [r for v in node.values() for r in _refs(v)]
    if isinstance(node, list):
        return [r for v in node for r in _refs(v)]
    return []


def readme_units() -> dict[tuple[str, str], str]:
    """(section, key) -> unit, from the key reference of cases/README.md (generated from the
    solver's key table by cases/keys.py: one row a dotted key, its unit the third column)."""
    units: dict[tuple[str, str], str] = {}
    for line in (REPO / "cases" / "README.md").read_text().splitlines():
        row = re.match(r"^\| `([\w.]+)` \| [^|]* \| ([^|]*) \|", line)
        if not row:
            continue
        section, _, key = (
            row.group(1).rpartition(".")
            if "." not in row.group(1)
            else (
                row.group(1).split(".", 1)[0],
                "",
                row.group(1).split(".", 1)[1],
            )
        )
        units[(section or "Case", key)] = row.group(2).strip()
    return units


#: The schema's units (x-unit, the descriptions' brackets) in the CF (UDUNITS) spelling of the
#: key table and the result's units attributes.
CF = {
    "m^2/s": "m2 s-1",
    "kg/m^3": "kg m-3",
    "m/s": "m s-1",
    "Pa/m": "Pa m-1",
    "m/s^2": "m s-2",
    "steps": "1",
    "[m, m^2, 1]": "[m, m2, 1]",
}


def schema_units(document: dict[str, Any], section: str, key: str) -> set[str | None]:
    """The x-unit of a section's key in the document (every model a psd.* key is in)."""
    schemas = document["components"]["schemas"]
    model = section.capitalize() if section != "Case" else "Case"
    *parents, leaf = key.split(".")
    if parents == ["psd"]:
        models = [n for n in schemas if n.startswith("Psd")]
    elif parents:
        models = [{"initial": "FluidInitial", "contact": "Contact"}[parents[0]]]
    else:
        models = [model]
    return {
        schemas[m]["properties"][leaf].get("x-unit")
        for m in models
        if leaf in schemas[m].get("properties", {})
    }


def test_units_are_the_readmes(document: dict[str, Any]) -> None:
    units = readme_units()
    assert len(units) > 50
    for (section, key), unit in units.items():
        if key == "psd.type":
            continue
        found = {CF.get(u, u) if u else None for u in schema_units(document, section, key)}
        expected = unit or None
        assert found == {expected}, f"{section}.{key}: README {unit!r}, schema {found}"
