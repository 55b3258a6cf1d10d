"""Mutated cases through the service's `POST /cases/check`: 200 with the solver's report that
says ok, or 422 with a detail for each fault (the schema's, the service's limits or the
solver's refusal), never 500 and never 503 while the solver is there."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, seed, settings

from case_mutations import EXAMPLES, SEED, case_yaml, mutated_case, replay_hint

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from fastapi.testclient import TestClient

    from lbdem.api.main import create_app
    from lbdem.config import Settings

    settings_ = Settings(
        data_dir=tmp_path_factory.mktemp("data"),
        solver=REPO / "solver" / "build" / "lbdem",
        cases_dir=REPO / "cases",
        api_keys="",
    )
    with TestClient(create_app(settings_), raise_server_exceptions=False) as c:
        yield c


def finite(value: Any) -> bool:
    """Whether JSON can carry it (no NaN or Infinity anywhere inside)."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(finite(v) for v in value.values())
    if isinstance(value, list):
        return all(finite(v) for v in value)
    return True


@seed(SEED)
@settings(
    max_examples=max(1, EXAMPLES // 2),
    deadline=None,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,
    ],
)
@given(mutated_case())
def test_check_answers_200_or_422_with_the_reason(client: Any, drawn: Any) -> None:
    base, changes, case = drawn
    # As the parsed case where JSON can carry it, else as the YAML a user would paste.
    body = {"case": case} if finite(case) else {"case_yaml": case_yaml(case)}
    r = client.post("/cases/check", json=body)
    where = f"{base} {changes} ({'case' if 'case' in body else 'case_yaml'}); {replay_hint()}"
    assert r.status_code in (200, 422), f"{where}: {r.status_code} {r.text[:1500]}"
    if r.status_code == 200:
        report = r.json()
        assert report["ok"] is True and not report["errors"], where
        return
    detail = r.json()["detail"]
    assert isinstance(detail, list) and detail, f"{where}: {detail!r}"
    for fault in detail:
        assert isinstance(fault.get("msg"), str) and fault["msg"].strip(), f"{where}: {fault!r}"
        assert isinstance(fault.get("loc"), list), f"{where}: {fault!r}"
