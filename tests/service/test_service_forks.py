"""Forks from a checkpoint (POST /jobs/{id}/fork) through the real API, Redis and worker.

A parent is stopped mid-run (its checkpoint at that step is kept), resumed and completed. A
fork at the stop's step with no change is bitwise the parent's own continuation; a fork at the
parent's end with a longer run is bitwise the longer case run straight by mpirun, and its rows
up to the fork's step are the parent's. The keys the solver's -restart refuses (the pressure
gradient, the contact law, ...) are refused with a 422 that names the key and the reason, and
the solver is asked too, so that the refusal stays the solver's own rule."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import yaml

from lbdem import forks
from lbdem.results import compare_results

from service_helpers import (
    BASE,
    SOLVER,
    direct_run,
    job_folder,
    needs_solver,
    tiny_case,
    wait_job,
    wait_running,
)

pytestmark = needs_solver

#: About 3 s of solver time on one rank; a checkpoint every 30 000 steps, so that with the stop's
#: there are three, the most the worker keeps by default (LBDEM_KEEP_CHECKPOINTS).
CASE = tiny_case(
    steps=60_000, name="forked", output={"series_interval": 500, "checkpoint_interval": 30_000}
)


@pytest.fixture(scope="module")
def parent(client: Any) -> dict[str, Any]:
    """CASE stopped mid-run through the API, then resumed to its end."""
    job_id = client.post("/jobs", json={"case": CASE}).json()["id"]
    wait_running(client, job_id)
    assert client.post(f"/jobs/{job_id}/stop").status_code == 202
    stopped = wait_job(client, job_id, timeout=30)
    assert stopped["status"] == "stopped", stopped
    assert client.post(f"/jobs/{job_id}/resume").status_code == 202
    job = wait_job(client, job_id, timeout=60)
    assert job["status"] == "completed", job
    return {**job, "stopped_at": stopped["progress"]["step"]}


def series_of(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        return {name: f["series"][name][()] for name in f["series"]}


def test_checkpoints_are_kept_for_forks(client: Any, parent: dict[str, Any]) -> None:
    steps = client.get(f"/jobs/{parent['id']}/checkpoints").json()["steps"]
    # the stop's checkpoint (kept as that attempt ended) and the last one of the run
    assert parent["stopped_at"] in steps and 60_000 in steps
    assert steps == sorted(steps)
    for step in steps:
        if step != 60_000:
            path = job_folder(parent["id"]) / "checkpoints" / f"step-{step}.h5"
            assert forks.checkpoint_step(path) == step


def test_fork_with_no_change_is_the_parents_continuation(
    client: Any, parent: dict[str, Any]
) -> None:
    step = parent["stopped_at"]
    r = client.post(f"/jobs/{parent['id']}/fork", json={"step": step})
    assert r.status_code == 201, r.text
    child = r.json()
    assert child["forked_from"] == {"job": parent["id"], "step": step}
    assert r.headers["Location"] == f"/jobs/{child['id']}"
    child = wait_job(client, child["id"], timeout=60)
    assert child["status"] == "completed", child
    folder = job_folder(child["id"])
    assert (folder / "case.yaml").read_text() == (
        job_folder(parent["id"]) / "case.yaml"
    ).read_text()
    log = (folder / "solver.log").read_text()
    assert "-restart result.h5.checkpoint.h5" in log
    first = next(json.loads(line) for line in log.splitlines() if '"progress"' in line)
    assert first["step"] > step  # it went on from the checkpoint, not from step 0
    assert compare_results(folder / "result.h5", job_folder(parent["id"]) / "result.h5") == []
    with h5py.File(folder / "result.h5", "r") as f:
        assert (f.attrs["forked_from_job"], int(f.attrs["forked_from_step"])) == (
            parent["id"],
            step,
        )
    listed = client.get(f"/jobs/{parent['id']}").json()["forks"]
    assert {"job": child["id"], "step": step} in listed


def test_fork_with_a_longer_run_is_the_longer_case(client: Any, parent: dict[str, Any]) -> None:
    r = client.post(
        f"/jobs/{parent['id']}/fork", json={"step": 60_000, "changes": {"run.steps": 70_000}}
    )
    assert r.status_code == 201, r.text
    child = wait_job(client, r.json()["id"], timeout=60)
    assert child["status"] == "completed", child
    folder = job_folder(child["id"])
    ran = yaml.safe_load((folder / "case.yaml").read_text())
    expected = yaml.safe_load((job_folder(parent["id"]) / "case.yaml").read_text())
    expected["run"]["steps"] = 70_000
    assert ran == expected
    straight = BASE / "direct-fork-longer"
    straight.mkdir()
    (straight / "in.yaml").write_text((folder / "case.yaml").read_text())
    reference = direct_run(straight / "in.yaml", straight / "run")
    assert compare_results(folder / "result.h5", reference) == []
    mine, theirs = (
        series_of(folder / "result.h5"),
        series_of(job_folder(parent["id"]) / "result.h5"),
    )
    before = mine["step"] <= 60_000
    assert before.sum() == len(theirs["step"]) and mine["step"][-1] == 70_000
    for name in ("step", "L_over_W", "mean_velocity"):
        if name in theirs:
            np.testing.assert_array_equal(mine[name][before], theirs[name])


def test_fork_with_another_gradient_goes_on_from_the_parents_state(
    client: Any, parent: dict[str, Any]
) -> None:
    """A fork with twice G (-restart -fork): the rows up to the fork are the parent's, those
    after it a new run's that speeds up, whose momentum still balances to round-off."""
    gradient = 2 * CASE["fluid"]["pressure_gradient"]
    r = client.post(
        f"/jobs/{parent['id']}/fork",
        json={"step": 30_000, "changes": {"fluid.pressure_gradient": gradient}},
    )
    assert r.status_code == 201, r.text
    child = wait_job(client, r.json()["id"], timeout=60)
    assert child["status"] == "completed", child
    folder = job_folder(child["id"])
    ran = yaml.safe_load((folder / "case.yaml").read_text())
    assert ran["fluid"]["pressure_gradient"] == gradient
    assert "-fork" in (folder / "solver.log").read_text()
    mine = series_of(folder / "result.h5")
    theirs = series_of(job_folder(parent["id"]) / "result.h5")
    np.testing.assert_array_equal(mine["step"], theirs["step"])
    before, after = mine["step"] <= 30_000, mine["step"] > 30_000
    np.testing.assert_array_equal(mine["mean_velocity"][before], theirs["mean_velocity"][before])
    assert np.all(mine["mean_velocity"][after] > theirs["mean_velocity"][after])
    assert np.all(mine["momentum_error"] < 1e-10)


def test_what_a_fork_cannot_change_is_refused(client: Any, parent: dict[str, Any]) -> None:
    url = f"/jobs/{parent['id']}/fork"
    for key, value, reason in (
        ("fluid.viscosity", 2.0e-6, "fluid.density and fluid.viscosity set"),
        ("particles.contact.young_modulus", 2.0e7, "young_modulus"),
        ("output.series_interval", 100, "the parent's output settings"),
        ("run.nonsense", 1, "not a key of the case"),
    ):
        r = client.post(url, json={"step": 60_000, "changes": {key: value}})
        assert r.status_code == 422, r.text
        [error] = r.json()["detail"]
        assert error["loc"] == ["body", "changes", key]
        assert error["msg"].startswith(f"{key} = {value!r}: a fork cannot change it: ")
        assert reason in error["msg"] and "run.steps, run.length_over_width" in error["msg"]
    r = client.post(url, json={"step": 12_345})
    assert r.status_code == 422
    [error] = r.json()["detail"]
    assert error["loc"] == ["body", "step"]
    assert error["msg"].startswith(f"step = 12345: job {parent['id']} has no checkpoint there; ")
    assert "60000" in error["msg"] and "LBDEM_KEEP_CHECKPOINTS" in error["msg"]
    r = client.post(url, json={"step": 60_000, "changes": {"run.steps": 60_000}})
    assert r.status_code == 422
    assert r.json()["detail"][0]["msg"] == (
        "run.steps = 60000 is not past the fork's step 60000: the child would run nothing"
    )
    assert client.get(f"/jobs/{parent['id']}").json()["status"] == "completed"


def test_the_solver_refuses_a_changed_pressure_gradient(
    parent: dict[str, Any], tmp_path: Path
) -> None:
    """A plain -restart with another G is refused (a restart continues its run): the service
    gives a fork -fork."""
    folder = job_folder(parent["id"])
    for name in ("case.yaml", "result.h5", "result.h5.checkpoint.h5"):
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    cmd = ["mpirun", "-n", "1"]
    if os.geteuid() == 0:
        cmd += ["--allow-run-as-root", "--oversubscribe"]
    cmd += [str(SOLVER), "case.yaml", "-output", "result.h5", "-restart"]
    cmd += ["result.h5.checkpoint.h5", "-fluid_pressure_gradient", "2e5", "-run_steps", "70000"]
    proc = subprocess.run(
        cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "belongs to another case" in proc.stdout + proc.stderr
    assert "the pressure gradient differ" in proc.stdout + proc.stderr


def test_keeping_is_bounded_and_links_the_file(tmp_path: Path) -> None:
    def checkpoint_at(step: int) -> None:
        new = tmp_path / "new.h5"
        with h5py.File(new, "w") as f:
            f.attrs["step"] = step
        os.replace(new, tmp_path / "result.h5.checkpoint.h5")  # as the solver replaces it

    keeper = forks.Keeper(tmp_path, limit=2)
    assert keeper.look() is None  # no checkpoint yet
    for step in (100, 200, 300):
        checkpoint_at(step)
        assert keeper.look() == step
        assert keeper.look() is None  # the same file, seen already
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == [
        "step-200.h5",
        "step-300.h5",
    ]
    live = (tmp_path / "result.h5.checkpoint.h5").stat().st_ino
    assert (tmp_path / "checkpoints" / "step-300.h5").stat().st_ino == live
    assert list(forks.checkpoints(tmp_path)) == [200, 300]
    assert forks.keep(tmp_path, 0) is None


def test_which_keys_a_fork_may_change() -> None:
    assert [forks.refusal(k) for k in forks.FORKABLE] == [None] * 7
    assert "solver/src/results/checkpoint.c" in str(forks.refusal("lattice.tau"))
    assert "a fork keeps them" in str(forks.refusal("particles.seed"))
    parent = {"run": {"steps": 10, "max_wall_time": 5.0}, "name": "x"}
    child = forks.changed_case(parent, {"run.steps": None, "run.length_over_width": 2.0})
    assert child == {"run": {"max_wall_time": 5.0, "length_over_width": 2.0}, "name": "x"}
    assert parent["run"] == {"steps": 10, "max_wall_time": 5.0}  # the parent's is untouched
    parent = {"particles": {"contact": {"friction": 0.5, "restitution": 0.8}}}
    child = forks.changed_case(parent, {"particles.contact.friction": 0.3})
    assert child == {"particles": {"contact": {"friction": 0.3, "restitution": 0.8}}}
    assert parent["particles"]["contact"]["friction"] == 0.5
