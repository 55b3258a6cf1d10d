"""Studies through the real API, Redis and worker: a sweep of two pressure gradients times
three packing seeds of a tiny bidisperse suspension. Each member equals the same case run by
mpirun, bit for bit; the aggregate's mean and 95% band are recomputed here from the members'
files; a resubmission is answered wholly by reuse (no run, no new file); a refused member's
422 names it and its key; another API key sees none of it; a stopped study resumes to the
same bits."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import h5py
import httpx
import numpy as np
import pytest
import yaml

from lbdem.config import Settings
from lbdem.results import read_case
from lbdem.reuse import fingerprint
from lbdem.solver import version_info
from lbdem.studies import (
    check_study,
    expand,
    parse_study,
    read_study_file,
    study_progress,
    t_quantile,
)

from service_helpers import (
    API_KEYS,
    BASE,
    direct_run,
    job_folder,
    needs_solver,
    suspension_channel,
    wait_until,
)

pytestmark = needs_solver

GRADIENTS = [2.0e6, 3.0e6]
SEEDS = 3


def suspension(steps: int = 300) -> dict[str, Any]:
    """About 14 particles of two sizes, packed at random (particles.seed), in a 20 x 24 x 20
    node channel between smooth walls: 300 steps take about 0.4 s on one rank."""
    particles = {
        "volume_fraction": 0.1,
        "density": 1000.0,
        "seed": 1,
        "psd": {
            "type": "bidisperse",
            "small_radius": 0.8e-6,
            "large_radius": 1.2e-6,
            "small_number_fraction": 0.6,
        },
        "contact": {"young_modulus": 1.0e7, "restitution": 0.8, "friction": 0.5},
        "hydrodynamic_radius": "contact",  # a_min / dx = 2, below the fitted radius's 2.5
    }
    return suspension_channel("study-base", particles, steps=steps, profile_interval=100)


def study(**changes: Any) -> dict[str, Any]:
    spec = {
        "name": "g-sweep",
        "base": suspension(),
        "axes": [{"key": "fluid.pressure_gradient", "values": GRADIENTS}],
        "seeds": SEEDS,
        "ranks": 1,
    }
    spec.update(changes)
    return spec


def wait_study(c: Any, study_id: str, timeout: float = 120, **kw: Any) -> dict[str, Any]:
    """Poll GET /studies/{id} until no member is queued or running."""

    def ended() -> Any:
        r = c.get(f"/studies/{study_id}", **kw)
        assert r.status_code == 200, r.text
        view = r.json()
        return view if view["status"] not in ("queued", "running") else None

    return dict(wait_until(ended, timeout, interval=0.2, what=f"study {study_id} to end"))


def datasets(path: Path) -> dict[str, np.ndarray]:
    """Every dataset but the wall clock (as tests/solver/conftest.py compares results)."""
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda name, obj: (
                out.__setitem__(name, obj[...]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return {k: v for k, v in out.items() if k != "series/wall_time"}


def assert_bitwise(a: Path, b: Path) -> None:
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    for name, value in da.items():
        assert value.dtype == db[name].dtype and np.array_equal(value, db[name]), name


@pytest.fixture(scope="module")
def finished(client: Any) -> dict[str, Any]:
    jobs_before = client.get("/jobs").json()["count"]
    r = client.post("/studies", json=study())
    assert r.status_code == 201, r.text
    assert r.headers["location"] == f"/studies/{r.json()['id']}"
    view = wait_study(client, r.json()["id"])
    return {"view": view, "jobs_before": jobs_before}


# Student's t, against closed forms and the tables.


def test_t_quantile_matches_closed_forms_and_tables() -> None:
    p = 0.975
    assert t_quantile(p, 1) == pytest.approx(math.tan(math.pi * (p - 0.5)), rel=1e-12)
    assert t_quantile(p, 2) == pytest.approx((2 * p - 1) / math.sqrt(2 * p * (1 - p)), rel=1e-12)
    assert round(t_quantile(p, 2), 6) == 4.302653
    assert round(t_quantile(p, 9), 6) == 2.262157
    assert round(t_quantile(p, 30), 6) == 2.042272
    assert t_quantile(0.025, 9) == pytest.approx(-2.262157, abs=1e-6)
    assert t_quantile(p, 1e7) == pytest.approx(1.959964, abs=1e-6)  # the normal's


def test_progress_sums_length_over_width_across_members() -> None:
    from lbdem.jobs import JobRecord, now
    from lbdem.schema import Progress

    def job(status: str, reached: float, asked: float) -> JobRecord:
        progress = Progress(rule="L_over_W", reached=reached, asked=asked)
        t = now()
        return JobRecord(
            id="0" * 32, seq=1, name="m", status=status, created_at=t, updated_at=t,
            progress=progress,
        )  # fmt: skip

    got = study_progress([(job("running", 1.0, 2.0), None), (job("completed", 3.9, 4.0), None)])
    assert got == {"rule": "L_over_W", "reached": 5.0, "asked": 6.0, "fraction": 5.0 / 6.0}


def test_axes_give_their_product_or_zip_and_seeds_a_count_or_a_list() -> None:
    axes = [
        {"key": "fluid.pressure_gradient", "values": [1.0, 2.0]},
        {"key": "particles.volume_fraction", "values": [0.1, 0.2]},
    ]
    product = parse_study(study(axes=axes, seeds=2))
    assert product.points() == [
        {"fluid.pressure_gradient": g, "particles.volume_fraction": phi}
        for g in (1.0, 2.0)
        for phi in (0.1, 0.2)
    ]
    assert product.seed_list() == [1, 2]
    zipped = parse_study(study(axes=axes, zip=True, seeds=[9, 4]))
    assert zipped.points() == [
        {"fluid.pressure_gradient": 1.0, "particles.volume_fraction": 0.1},
        {"fluid.pressure_gradient": 2.0, "particles.volume_fraction": 0.2},
    ]
    members = expand(zipped, suspension())
    assert [(m.point, m.seed) for m in members] == [(0, 9), (0, 4), (1, 9), (1, 4)]
    assert members[3].case.particles.seed == 4
    assert members[3].case.fluid.pressure_gradient == 2.0
    assert members[3].case.name == (
        "g-sweep [fluid.pressure_gradient=2.0, particles.volume_fraction=0.2, seed=4]"
    )


# The check.


def test_study_check_reports_each_member_and_the_cost(client: Any) -> None:
    r = client.post("/studies/check", json=study())
    assert r.status_code == 200, r.text
    check = r.json()
    assert check["member_count"] == len(GRADIENTS) * SEEDS
    members = check["members"]
    assert [(m["axes"]["fluid.pressure_gradient"], m["seed"]) for m in members] == [
        (g, s) for g in GRADIENTS for s in range(1, SEEDS + 1)
    ]
    # a member's report is the one POST /cases/check gives for its case written by hand
    case = suspension()
    case["fluid"]["pressure_gradient"], case["particles"]["seed"] = GRADIENTS[1], 2
    case["name"] = "g-sweep [fluid.pressure_gradient=3000000.0, seed=2]"
    one = client.post("/cases/check", json={"case": case, "ranks": 1})
    assert one.status_code == 200, one.text
    assert members[4]["report"] == one.json()
    updates = [m["report"]["lattice"]["nodes"] * m["report"]["steps"] for m in members]
    assert check["lattice_updates"] == pytest.approx(sum(updates), rel=1e-12)
    assert check["core_hours"] == pytest.approx(sum(updates) / 12.43e6 / 3600, rel=1e-12)
    memory = [m["report"]["memory_bytes"] for m in members]
    assert check["memory_bytes_total"] == sum(memory) and check["memory_bytes_max"] == max(memory)
    # the same function from Python, on a study file whose base is a case file beside it
    folder = BASE / "study-file"
    folder.mkdir(exist_ok=True)
    (folder / "base.yaml").write_text(yaml.safe_dump(suspension()))
    (folder / "sweep.yaml").write_text(yaml.safe_dump({**study(), "base": "base.yaml"}))
    from_python, _ = check_study(read_study_file(folder / "sweep.yaml"), Settings())
    assert from_python.model_dump(mode="json") == check


def test_only_a_queued_or_running_job_can_be_stopped(client: Any, finished: Any) -> None:
    job = finished["view"]["members"][0]["job_id"]
    r = client.post(f"/jobs/{job}/stop")
    assert r.status_code == 409
    assert (
        r.json()["detail"] == "only a queued or running job can be stopped; this one is completed"
    )
    r = client.post(f"/studies/{finished['view']['id']}/stop")  # nothing to stop: none applied
    assert r.status_code == 202 and r.json()["applied"] == []


def test_a_refused_member_refuses_the_study_naming_it_and_its_key(client: Any) -> None:
    before = client.get("/jobs").json()["count"]
    spec = study(axes=[{"key": "particles.volume_fraction", "values": [0.1, 0.9]}], seeds=[4])
    for path in ("/studies/check", "/studies"):
        r = client.post(path, json=spec)
        assert r.status_code == 422, r.text
        (error,) = r.json()["detail"]
        assert error["member"]["axes"] == {"particles.volume_fraction": 0.9}
        assert error["member"]["seed"] == 4
        assert error["loc"] == ["body", "members", 1, "case", "particles", "volume_fraction"]
        assert "member 1 (particles.volume_fraction=0.9, seed=4)" in error["msg"]
        assert "random close packing" in error["msg"]
    # a value the case schema refuses, by the key's path in that member's case
    spec = study(axes=[{"key": "fluid.viscosity", "values": [1.0e-6, -1.0]}], seeds=[1])
    r = client.post("/studies", json=spec)
    assert r.status_code == 422, r.text
    (error,) = r.json()["detail"]
    assert error["loc"] == ["body", "members", 1, "case", "fluid", "viscosity"]
    assert error["member"]["axes"] == {"fluid.viscosity": -1.0}
    assert client.get("/jobs").json()["count"] == before  # nothing was queued


def test_study_file_refusals_name_the_key(client: Any) -> None:
    cases = [
        (study(zip=True, axes=[
            {"key": "fluid.pressure_gradient", "values": [1.0, 2.0]},
            {"key": "particles.volume_fraction", "values": [0.1]},
        ]), "zip: true needs axes of equal length"),
        (study(axes=[{"key": "particles.seed", "values": [1, 2]}]), "give the seeds under"),
        (study(seeds=[1, 1]), "a seed appears twice"),
        (study(launcher="slurm"), "launcher = 'slurm'"),
        (study(ranks=5), "ranks = 5 exceeds the limit of 4"),
        (study(base="no-such-case"), "base = 'no-such-case' is not a bundled case"),
    ]  # fmt: skip
    for spec, said in cases:
        r = client.post("/studies/check", json=spec)
        assert r.status_code == 422, r.text
        (error,) = r.json()["detail"]
        assert said in error["msg"], error


# The study that ran.


def test_every_member_is_a_job_equal_to_the_direct_run(client: Any, finished: Any) -> None:
    view = finished["view"]
    assert view["status"] == "completed", view
    assert view["counts"] == {"completed": 6} and view["reused"] == 0
    assert view["progress"] == {
        "rule": "steps",
        "reached": 1800.0,
        "asked": 1800.0,
        "fraction": 1.0,
    }
    listed = {j["id"]: j for j in client.get("/jobs", params={"limit": 1000}).json()["data"]}
    for m in view["members"]:
        job = listed[m["job_id"]]  # an ordinary job: listed, fetchable
        assert job["status"] == "completed" and job["study"] == view["id"]
        folder = job_folder(m["job_id"])
        case = yaml.safe_load((folder / "case.yaml").read_text())
        assert case["fluid"]["pressure_gradient"] == m["axes"]["fluid.pressure_gradient"]
        assert case["particles"]["seed"] == m["seed"]
        got = client.get(m["result_url"])
        assert got.status_code == 200
        downloaded = BASE / f"study-member-{m['index']}.h5"
        downloaded.write_bytes(got.content)
        direct = direct_run(folder / "case.yaml", BASE / f"direct-study-{m['index']}")
        assert_bitwise(downloaded, direct)
        # the case the fingerprint hashes is the one the run resolved into its result
        resolved = read_case(downloaded)
        given = {k: v for k, v in case.items() if k != "output"}  # file names are the server's
        given["particles"] = {k: v for k, v in case["particles"].items() if k != "psd"}
        assert_given_in(given, resolved)  # (the psd is resolved into species)


def assert_given_in(given: Any, resolved: Any, where: str = "case") -> None:
    """Every key the case gives has the same value in the resolved case."""
    if isinstance(given, dict):
        for k, v in given.items():
            assert k in resolved, f"{where}.{k}"
            assert_given_in(v, resolved[k], f"{where}.{k}")
    else:
        assert given == resolved, where


def _read_member(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path) as f:
        order = np.argsort(f["species/radius"][...])
        c_j = f["series/C_j"][...][:, order]
        return {
            "x": f["series/L_over_W"][...],
            "C": f["series/C"][...],
            "C_sigma": f["series/C_sigma"][...],
            "C_j": c_j,
            "S": 2.0 * (c_j[:, 0] - c_j[:, 1]),
        }


def test_aggregate_is_the_mean_and_t_band_over_seeds(client: Any, finished: Any) -> None:
    view = finished["view"]
    r = client.get(f"/studies/{view['id']}/result")
    assert r.status_code == 200, r.text
    path = BASE / "study-aggregate.h5"
    path.write_bytes(r.content)
    runs = {
        m["job_id"]: _read_member(job_folder(m["job_id"]) / "result.h5") for m in view["members"]
    }
    start = max(run["x"][0] for run in runs.values())
    end = min(run["x"][-1] for run in runs.values())
    grid = np.linspace(start, end, max(len(run["x"]) for run in runs.values()))
    t = (2 * 0.975 - 1) / math.sqrt(2 * 0.975 * 0.025)  # t_{0.975, 2}, in closed form
    with h5py.File(path) as f:
        assert f.attrs["confidence"] == 0.95 and f.attrs["members_included"] == 6
        np.testing.assert_allclose(f["L_over_W"][...], grid, rtol=0, atol=1e-15)
        for p, g in enumerate(GRADIENTS):
            point = f[f"points/{p}"]
            ids = [m["job_id"] for m in view["members"] if m["point"] == p]
            assert point.attrs["n"] == SEEDS and yaml.safe_load(point.attrs["job_ids"]) == ids
            assert yaml.safe_load(point.attrs["axes"]) == {"fluid.pressure_gradient": g}
            for q in ("C", "C_sigma", "S", "C_j"):
                values = []
                for job_id in ids:
                    run = runs[job_id]
                    y = run[q]
                    values.append(
                        np.interp(grid, run["x"], y)
                        if y.ndim == 1
                        else np.column_stack(
                            [np.interp(grid, run["x"], y[:, j]) for j in range(y.shape[1])]
                        )
                    )
                v = np.array(values)
                mean = v.sum(axis=0) / SEEDS
                sd = np.sqrt(((v - mean) ** 2).sum(axis=0) / (SEEDS - 1))
                half = t * sd / math.sqrt(SEEDS)
                for name, want in (("mean", mean), ("lower", mean - half), ("upper", mean + half)):
                    np.testing.assert_allclose(point[q][name][...], want, rtol=0, atol=1e-12)
        members = f["members"]
        assert [s.decode() for s in members["job_id"][...]] == [
            m["job_id"] for m in view["members"]
        ]
        assert [s.decode() for s in members["result_url"][...]] == [
            f"/jobs/{m['job_id']}/result" for m in view["members"]
        ]
        assert list(members["seed"][...]) == [1, 2, 3, 1, 2, 3]


def test_aggregate_equals_the_ensemble_scripts_on_the_same_members(
    client: Any, finished: Any
) -> None:
    """cases/scaled/ensemble.py, the by-hand average a study replaces, read on the same members:
    its S (species ordered by radius, 2 (C_small - C_large)), C and C_Sigma put on the study's
    grid, averaged with its mean_and_error, give the aggregate's mean, and its standard error
    times t_{0.975, n-1} the aggregate's half width (cases/studies/scaled-b2-seeds.yaml is the
    same comparison on the scaled B2 case, in the closing note)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "ensemble", Path(__file__).resolve().parents[2] / "cases" / "scaled" / "ensemble.py"
    )
    assert spec is not None and spec.loader is not None
    ensemble = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ensemble)
    view = finished["view"]
    r = client.get(f"/studies/{view['id']}/result")
    assert r.status_code == 200, r.text
    path = BASE / "study-aggregate-ensemble.h5"
    path.write_bytes(r.content)
    t = t_quantile(0.975, SEEDS - 1)
    with h5py.File(path) as f:
        grid = f["L_over_W"][...]
        for p in range(len(GRADIENTS)):
            ids = [m["job_id"] for m in view["members"] if m["point"] == p]
            runs = [ensemble.read_run(job_folder(i) / "result.h5") for i in ids]
            for q in ("S", "C", "C_sigma"):
                on_grid = [np.interp(grid, run["L_over_W"], run[q]) for run in runs]
                pairs = [ensemble.mean_and_error(list(col)) for col in np.array(on_grid).T]
                mean = np.array([m for m, _ in pairs])
                half = t * np.array([se for _, se in pairs])
                point = f[f"points/{p}/{q}"]
                np.testing.assert_allclose(point["mean"][...], mean, rtol=0, atol=1e-12)
                np.testing.assert_allclose(point["half_width"][...], half, rtol=0, atol=1e-12)
                assert np.ptp(mean) > 0  # the members' series move: the comparison has content


def test_a_resubmission_is_answered_wholly_by_reuse(client: Any, finished: Any) -> None:
    first = finished["view"]
    r = client.post("/studies", json=study())
    assert r.status_code == 201, r.text
    again = r.json()
    assert again["status"] == "completed" and again["reused"] == 6  # at once, no run
    build = version_info(Settings())
    for old, new in zip(first["members"], again["members"], strict=True):
        assert new["reused_from"] == old["job_id"] != new["job_id"]
        job = client.get(f"/jobs/{new['job_id']}").json()
        assert job["status"] == "completed" and job["attempts"] == []
        assert job["reused_from"] == old["job_id"] and job["study"] == again["id"]
        source = client.get(f"/jobs/{old['job_id']}").json()
        # the fingerprint known before a run is the one the worker stored after it
        case_yaml = (job_folder(old["job_id"]) / "case.yaml").read_text()
        assert source["fingerprint"] == fingerprint(case_yaml, build) == job["fingerprint"]
        # no new result was written: the member's result is the source's file itself
        a, b = job_folder(old["job_id"]) / "result.h5", job_folder(new["job_id"]) / "result.h5"
        assert os.stat(a).st_ino == os.stat(b).st_ino
        assert not (job_folder(new["job_id"]) / "solver.log").exists()
        assert client.get(new["result_url"]).content == client.get(old["result_url"]).content


def test_another_api_key_sees_none_of_a_study(api_url: str) -> None:
    alice, bob = ({"X-API-Key": k} for k in API_KEYS)
    spec = study(base=suspension(steps=50), axes=[], seeds=[7, 8], name="alice's")
    with httpx.Client(base_url=api_url, timeout=60) as c:
        r = c.post("/studies", json=spec, headers=alice)
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        assert r.json()["reused"] == 0  # another key's runs are not reused
        # the other test modules' jobs and studies of either key may be there too: none of ours
        members = {m["job_id"] for m in r.json()["members"]}
        assert sid not in {s["id"] for s in c.get("/studies", headers=bob).json()["data"]}
        for method, path in (
            ("GET", ""),
            ("GET", "/result"),
            ("POST", "/stop"),
            ("POST", "/cancel"),
        ):
            assert c.request(method, f"/studies/{sid}{path}", headers=bob).status_code == 404
        bobs = {j["id"] for j in c.get("/jobs?limit=1000", headers=bob).json()["data"]}
        assert members and not members & bobs
        assert c.post("/studies", json=spec).status_code == 401
        view = wait_study(c, sid, headers=alice)
        assert view["status"] == "completed"
        assert sid in [s["id"] for s in c.get("/studies", headers=alice).json()["data"]]
        remove_jobs(c, view, alice)
        gone = c.get(f"/studies/{sid}", headers=alice).json()  # the study outlives its jobs
        assert [m["status"] for m in gone["members"]] == ["removed", "removed"]
        assert gone["status"] == "cancelled"
        r = c.get(f"/studies/{sid}/result", headers=alice)
        assert r.status_code == 409 and "no member of the study has completed" in r.text


def remove_jobs(c: Any, view: dict[str, Any], headers: dict[str, str]) -> None:
    """Remove a finished study's member jobs (DELETE /jobs/{id}): the other tests of the
    API key count its jobs."""
    for m in view["members"]:
        assert c.delete(f"/jobs/{m['job_id']}", headers=headers).status_code == 204


def test_a_stopped_study_resumes_to_the_same_bits(client: Any) -> None:
    base = suspension(steps=3000)
    base["output"]["series_interval"] = 100
    spec = study(base=base, axes=[], seeds=[5, 6], name="stop-me")
    r = client.post("/studies", json=spec)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]

    def first_running() -> Any:
        first = client.get(f"/studies/{sid}").json()["members"][0]
        return first["status"] == "running" and first["fraction"] > 0

    wait_until(first_running, 60, what="the first member running with progress")
    stopped = client.post(f"/studies/{sid}/stop")
    assert stopped.status_code == 202, stopped.text
    view = wait_study(client, sid)
    assert view["status"] == "stopped", view
    assert [m["status"] for m in view["members"]] == ["stopped", "stopped"], view
    assert view["members"][0]["message"].startswith("stopped by request at step ")
    assert view["members"][1]["message"] == "stopped before it started; resume queues it"
    resumed = client.post(f"/studies/{sid}/resume")
    assert resumed.status_code == 202 and len(resumed.json()["applied"]) == 2
    view = wait_study(client, sid)
    assert view["status"] == "completed", view
    first, second = (client.get(m["job_url"]).json() for m in view["members"])
    # the member stopped mid-run went on from its checkpoint to the bits of an unbroken run
    folder = job_folder(first["id"])
    assert_bitwise(folder / "result.h5", direct_run(folder / "case.yaml", BASE / "direct-stop"))
    assert [a["outcome"] for a in first["attempts"]] == ["stopped", "completed"]
    assert [a["outcome"] for a in second["attempts"]] == ["completed"]  # it had not started
    assert "resuming from result.h5.checkpoint.h5" in client.get(f"/jobs/{first['id']}/log").text


def test_the_study_commands(api_url: str, tmp_path: Path) -> None:
    """lbdem study check|submit --wait|status|fetch, on a study file whose base is a case file
    beside it (read relative to the study file and sent inline)."""
    import subprocess

    from service_helpers import VENV_BIN

    (tmp_path / "base.yaml").write_text(yaml.safe_dump(suspension(steps=50)))
    spec = {"name": "by-cli", "base": "base.yaml", "seeds": [2, 3]}
    (tmp_path / "study.yaml").write_text(yaml.safe_dump(spec))
    env = {**os.environ, "LBDEM_URL": api_url, "LBDEM_API_KEY": API_KEYS[0]}

    def lbdem(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [str(VENV_BIN / "lbdem"), "study", *args],
            cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env, check=False,
        )  # fmt: skip

    checked = lbdem("check", "study.yaml")
    assert checked.returncode == 0, checked.stderr
    assert "by-cli [seed=3]" not in checked.stdout and "seed=3: 50 steps" in checked.stdout
    assert checked.stdout.splitlines()[-1].startswith("2 members, ")
    submitted = lbdem("submit", "study.yaml", "--wait", "--poll", "0.2")
    assert submitted.returncode == 0, submitted.stderr
    sid = submitted.stdout.strip()
    assert f"{sid}  completed  100.0%  by-cli  (2 members: 2 completed" in submitted.stderr
    status = lbdem("status", sid)
    assert status.returncode == 0 and len(status.stdout.splitlines()) == 3, status.stdout
    fetched = lbdem("fetch", sid, "-o", "agg.h5")
    assert fetched.returncode == 0, fetched.stderr
    with h5py.File(tmp_path / "agg.h5") as f:
        assert f.attrs["study_id"] == sid and f.attrs["members_included"] == 2
    refused = lbdem("status", "0" * 32)
    assert refused.returncode == 2 and "Study not found" in refused.stderr
    with httpx.Client(base_url=api_url, timeout=60) as c:
        view = c.get(f"/studies/{sid}", headers={"X-API-Key": API_KEYS[0]}).json()
        remove_jobs(c, view, {"X-API-Key": API_KEYS[0]})


def test_a_failing_member_leaves_the_others_and_the_aggregate_says_so(client: Any) -> None:
    # one packing iteration is too few for this packing: the solver refuses it when the run
    # starts (exit 2), which -check cannot foresee
    axes = [{"key": "particles.packing_iterations", "values": [400_000, 1]}]
    r = client.post("/studies", json=study(axes=axes, seeds=[1], name="one-fails"))
    assert r.status_code == 201, r.text
    view = wait_study(client, r.json()["id"])
    assert [m["status"] for m in view["members"]] == ["completed", "failed"], view
    assert "refused" in view["members"][1]["message"]
    assert view["status"] == "partial" and view["counts"] == {"completed": 1, "failed": 1}
    got = client.get(f"/studies/{view['id']}/result")
    assert got.status_code == 200, got.text
    path = BASE / "one-fails.h5"
    path.write_bytes(got.content)
    with h5py.File(path) as f:
        assert f.attrs["members_included"] == 1 and f.attrs["members_total"] == 2
        assert list(f["members/included"][...]) == [True, False]
        assert f["points/1"].attrs["n"] == 0 and "C" not in f["points/1"]
        assert np.all(np.isnan(f["points/0/C/half_width"][...]))  # one seed: no band
