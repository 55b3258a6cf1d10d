"""The web page's server side without a browser: pages, static files, the overrides of the
submit form (POST /ui/compose), and the redirect from /."""

from __future__ import annotations

from typing import Any

import yaml

from lbdem.api.routes.ui import PLOT_TITLES
from lbdem.plots import VIEWS

CASE = "name: x\nrun:\n  steps: 3\noutput: {series_interval: 10}\n"


def test_pages_and_static_files(client: Any) -> None:
    r = client.get("/", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/ui/"
    for path, page in (("/ui/", "jobs"), ("/ui/submit", "submit"), ("/ui/jobs/" + "a" * 32, "job")):
        r = client.get(path)
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
        assert f'data-page="{page}"' in r.text
        assert "http://" not in r.text and "https://" not in r.text  # nothing from elsewhere
    job = client.get("/ui/jobs/" + "a" * 32).text
    assert 'data-job-id="' + "a" * 32 + '"' in job
    for name in VIEWS:  # every view of the paper has a place on the job page
        assert f'data-plot="{name}"' in job and name in PLOT_TITLES
    assert client.get("/ui/jobs/not-an-id").status_code == 422
    for name, kind in (("app.js", "javascript"), ("app.css", "text/css")):
        r = client.get(f"/ui/static/{name}")
        assert r.status_code == 200 and kind in r.headers["content-type"]
        assert "http://" not in r.text and "https://" not in r.text
    assert "/ui/" not in client.get("/openapi.json").json()["paths"]


def test_compose_applies_overrides(client: Any) -> None:
    body = {
        "case_yaml": CASE,
        "overrides": "run.steps = 500\n# a comment\n\nfluid.density: 1000.0\noutput.profile_bins=8",
    }
    r = client.post("/ui/compose", json=body)
    assert r.status_code == 200, r.text
    case = yaml.safe_load(r.json()["case_yaml"])
    assert case == {
        "name": "x",
        "run": {"steps": 500},
        "output": {"series_interval": 10, "profile_bins": 8},
        "fluid": {"density": 1000.0},
    }
    assert client.post("/ui/compose", json={"case_yaml": CASE}).json()["case_yaml"] == (
        yaml.safe_dump(yaml.safe_load(CASE), sort_keys=False)
    )


def test_compose_refusals(client: Any) -> None:
    def refused(case: str, overrides: str) -> list[dict[str, Any]]:
        r = client.post("/ui/compose", json={"case_yaml": case, "overrides": overrides})
        assert r.status_code == 422, r.text
        return list(r.json()["detail"])

    (e,) = refused(CASE, "run.steps = 5\nnot an override")
    assert e["loc"] == ["body", "overrides", 2] and "section.key = value" in e["msg"]
    (e,) = refused(CASE, "name.first = 1")
    assert "name is not a section" in e["msg"]
    (e,) = refused(CASE, "run..steps = 1")
    assert e["loc"] == ["body", "overrides", 1]
    (e,) = refused("a: [1, 2", "")
    assert e["loc"] == ["body", "case_yaml"] and "invalid YAML" in e["msg"]
    (e,) = refused("- 1\n- 2\n", "")
    assert "mapping" in e["msg"]
    (e,) = refused(CASE, "run.steps = 1\nrun.max_wall_time = [1, 2")  # a value that is not YAML
    assert e["loc"] == ["body", "overrides", 2] and "invalid YAML" in e["msg"]
