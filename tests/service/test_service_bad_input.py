"""Bad input: each kind gets its status code and a message, and the service keeps serving."""

from __future__ import annotations

from typing import Any

import pytest
import yaml

from service_helpers import needs_solver, tiny_case

pytestmark = needs_solver


def locs(response: Any) -> list[str]:
    return [".".join(map(str, e["loc"])) for e in response.json()["detail"]]


def msgs(response: Any) -> str:
    return " | ".join(e["msg"] for e in response.json()["detail"])


@pytest.fixture(autouse=True)
def still_serving(client: Any) -> Any:
    """After every bad request the service still answers."""
    yield
    assert client.get("/health").status_code == 200


def test_malformed_json(client: Any) -> None:
    r = client.post("/jobs", content=b'{"case": {', headers={"content-type": "application/json"})
    assert r.status_code == 400
    assert r.json()["detail"].startswith("malformed JSON")


def test_json_not_an_object(client: Any) -> None:
    r = client.post("/jobs", json=[1, 2])
    assert r.status_code == 422 and "JSON object" in msgs(r)


def test_malformed_yaml_body(client: Any) -> None:
    r = client.post(
        "/jobs", content=b"name: x\ndomain: [1, 2\n", headers={"content-type": "application/yaml"}
    )
    assert r.status_code == 400
    detail = r.json()["detail"][0]
    assert detail["loc"] == ["body"] and "invalid YAML at line" in detail["msg"]


def test_malformed_case_yaml_field(client: Any) -> None:
    r = client.post("/jobs", json={"case_yaml": "name: x\n  bad: indent: here\n"})
    assert r.status_code == 422
    assert locs(r) == ["body.case_yaml"] and "invalid YAML at line 2" in msgs(r)


def test_yaml_aliases_refused(client: Any) -> None:
    text = "name: &a x\ndomain: *a\n"
    r = client.post("/jobs", json={"case_yaml": text})
    assert r.status_code == 422 and "aliases are not allowed" in msgs(r)


def test_unknown_keys_named(client: Any) -> None:
    case = tiny_case(lattice={"dx": 0.4e-6, "tua": 1.0}, colour="blue")
    r = client.post("/jobs", json={"case": case})
    assert r.status_code == 422
    assert set(locs(r)) == {"body.case.lattice.tua", "body.case.colour"}
    assert "Extra inputs are not permitted" in msgs(r)


def test_wrong_types_and_missing_fields(client: Any) -> None:
    case = tiny_case(run={"steps": "many"}, walls={"type": "bumpy"})
    del case["domain"]["width"]
    r = client.post("/jobs", json={"case": case, "ranks": "two"})
    assert r.status_code == 422
    assert set(locs(r)) == {"body.ranks"}  # the envelope first
    r = client.post("/jobs", json={"case": case, "ranks": 1})
    assert r.status_code == 422
    assert set(locs(r)) == {"body.case.domain.width", "body.case.run.steps", "body.case.walls.type"}


def test_neither_or_both_case_forms(client: Any) -> None:
    r = client.post("/jobs", json={"ranks": 1})
    assert r.status_code == 422 and "exactly one of case and case_yaml" in msgs(r)
    text = yaml.safe_dump(tiny_case())
    r = client.post("/jobs", json={"case": tiny_case(), "case_yaml": text})
    assert r.status_code == 422 and "exactly one of case and case_yaml" in msgs(r)


def test_physics_the_solver_refuses(client: Any) -> None:
    before = client.get("/jobs").json()["count"]
    r = client.post("/jobs", json={"case": tiny_case(lattice={"tau": 0.5})})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail[0]["type"] == "solver_refused" and "lattice.tau" in detail[0]["msg"]
    r = client.post("/jobs", json={"case": tiny_case(fluid={"pressure_gradient": 1e12})})
    assert r.status_code == 422 and "mach" in msgs(r).lower()
    # The check runs on the job's rank count: too many ranks for the lattice is refused.
    thin = tiny_case(
        domain={"length": 0.8e-6, "width": 0.8e-6, "depth": 0.4e-6}, output={"profile_bins": 2}
    )
    assert client.post("/cases/check", json={"case": thin, "ranks": 2}).status_code == 200
    r = client.post("/jobs", json={"case": thin, "ranks": 4})
    assert r.status_code == 422 and msgs(r).startswith("ranks = 4: ")
    assert client.get("/jobs").json()["count"] == before  # nothing was queued


def test_oversized_body(client: Any) -> None:
    case = tiny_case()
    case["name"] = "x"
    body = yaml.safe_dump(case) + "#" + "x" * 300_000 + "\n"
    r = client.post("/jobs", json={"case_yaml": body})
    assert r.status_code == 413
    assert "larger than the limit of 200000 bytes" in r.json()["detail"]


def test_oversized_body_without_content_length(client: Any) -> None:
    def chunks() -> Any:
        for _ in range(30):
            yield b"x" * 10_000

    r = client.post("/jobs", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_path_like_names(client: Any) -> None:
    for bad in ("../../etc/passwd", "/tmp/x.h5", "sub/dir.h5", ".hidden.h5"):
        r = client.post("/jobs", json={"case": tiny_case(output={"file": bad})})
        assert r.status_code == 422, bad
        assert locs(r) == ["body.case.output.file"], bad
        r = client.post("/jobs", json={"case": tiny_case(output={"checkpoint_file": bad})})
        assert r.status_code == 422 and locs(r) == ["body.case.output.checkpoint_file"]
    for bad in ("..", "..%2F..%2Fetc", "x" * 32, "0" * 31, "%2e%2e"):
        r = client.get(f"/jobs/{bad}", follow_redirects=False)
        # The client resolves /jobs/.. to /, which redirects to the web page: no job either way.
        assert r.status_code == 404 or (bad == ".." and r.headers["location"] == "/ui/"), bad
        assert client.get(f"/jobs/{bad}/result").status_code == 404, bad
    assert client.get("/jobs/0123456789abcdef0123456789abcdef/plots/..%2Fx.png").status_code == 404


def test_plain_file_name_is_replaced_by_the_servers(client: Any) -> None:
    r = client.post("/jobs", json={"case": tiny_case(steps=20, output={"file": "mine.h5"})})
    assert r.status_code == 201
    from service_helpers import job_folder, wait_job

    job = wait_job(client, r.json()["id"])
    assert job["status"] == "completed"
    folder = job_folder(job["id"])
    assert (folder / "result.h5").is_file() and not (folder / "mine.h5").exists()
    assert "file:" not in (folder / "case.yaml").read_text()


def test_names_with_control_characters(client: Any) -> None:
    r = client.post("/jobs", json={"case": tiny_case(name="a\nb")})
    assert r.status_code == 422 and locs(r) == ["body.case.name"]


def test_limits(client: Any) -> None:
    r = client.post("/jobs", json={"case": tiny_case(), "ranks": 5})
    assert r.status_code == 422 and "ranks = 5 exceeds the limit of 4" in msgs(r)
    r = client.post("/jobs", json={"case": tiny_case(steps=6_000_000)})
    assert r.status_code == 422 and "run.steps = 6000000 exceeds the limit of 5000000" in msgs(r)
    big = tiny_case(domain={"length": 64e-6, "width": 64e-6, "depth": 64e-6})
    r = client.post("/jobs", json={"case": big})
    assert r.status_code == 422 and "lattice nodes exceed the limit of 100000" in msgs(r)
    r = client.post("/jobs", json={"case": tiny_case(run={"max_wall_time": 1e6})})
    assert r.status_code == 422 and "exceeds the limit of 120 s" in msgs(r)
    r = client.post("/jobs", json={"case": tiny_case()}, params={"ranks": 0})
    assert r.status_code == 422


def test_unsupported_media_type(client: Any) -> None:
    r = client.post("/jobs", content=b"<case/>", headers={"content-type": "application/xml"})
    assert r.status_code == 415 and "application/yaml" in r.json()["detail"]


def test_raw_yaml_body_is_accepted(client: Any) -> None:
    r = client.post(
        "/jobs",
        content=yaml.safe_dump(tiny_case(steps=30)).encode(),
        headers={"content-type": "application/yaml"},
        params={"ranks": 2},
    )
    assert r.status_code == 201, r.text
    assert r.json()["ranks"] == 2


def test_non_finite_and_extreme_numbers(client: Any) -> None:
    """.inf and .nan in pasted YAML are refused where they are read (422, never 500); a domain
    too large to count in a double is the service's limit; the solver's refusal of an overflow
    comes back as 422 with its message."""
    case = tiny_case()
    text = yaml.safe_dump(case).replace("depth: 1.6e-06", "depth: .inf")
    assert "depth: .inf" in text
    r = client.post("/cases/check", json={"case_yaml": text})
    assert r.status_code == 422 and locs(r) == ["body.case_yaml.domain.depth"]
    assert "finite number" in msgs(r)
    huge = tiny_case(domain={"length": 1e300, "width": 6.4e-6, "depth": 1.6e-6})
    huge["lattice"]["dx"] = 1e-300
    r = client.post("/cases/check", json={"case": huge})
    assert r.status_code == 422 and "inf lattice nodes exceed the limit of 100000" in msgs(r)
    thin = tiny_case(fluid={"viscosity": 1.0e-300})  # the solver's refusal: a force of inf
    r = client.post("/cases/check", json={"case": thin})
    assert r.status_code == 422 and r.json()["detail"][0]["type"] == "solver_refused"
    assert "(from fluid.viscosity = 1e-300 m^2/s) is inf, not a finite number" in msgs(r)
