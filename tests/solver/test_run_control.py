"""Stop rules, guards, signals, progress lines and exit codes (DESIGN.md 6)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import MPI_ENV, SOLVER, channel_case, read_result, run_case, write_case


def test_steps_rule_and_progress_lines(tmp_path):
    run = run_case(channel_case(steps=250), tmp_path)
    assert run.returncode == 0, run.stderr
    events = run.events()
    assert events[0]["event"] == "start" and events[0]["steps"] == 250 and events[0]["ranks"] == 1
    assert events[-2]["event"] == "progress" and events[-2]["step"] == 250
    assert events[-1] == {
        "event": "end",
        "status": "completed",
        "step": 250,
        "message": events[-1]["message"],
    }
    result = read_result(run.result)
    assert result.attrs["status"] == "completed" and result.attrs["format"] == "lbdem-result/1"
    assert list(result.series["step"]) == [50, 100, 150, 200, 250]
    assert list(result.profiles["step"]) == [100, 200, 250]  # the last step always has its rows
    assert "fluid:" in result.attrs["case"] and "steps: 250" in result.attrs["case"]
    assert result.timing["mlups"] > 0 and result.timing["collide_stream"] > 0


def test_time_rule(tmp_path):
    """run.time = 1e-6 s at dt = 2.6667e-8 s: ceil(37.5) = 38 steps."""
    run = run_case(channel_case(time=1.0e-6), tmp_path)
    result = read_result(run.result)
    assert result.series["step"][-1] == 38
    assert result.series["time"][-1] == pytest.approx(38 * result.lattice["dt"], rel=1e-15)


def test_length_rule_stops_at_the_first_step_past_it(tmp_path):
    case = channel_case(length_over_width=0.002)
    case["output"]["series_interval"] = 1
    run = run_case(case, tmp_path)
    assert run.returncode == 0, run.stderr
    lw = read_result(run.result).series["L_over_W"]
    assert lw[-1] >= 0.002 > lw[-2]


def test_mach_above_one_stops_unstable_and_keeps_rows(tmp_path):
    """A force the Mach limit would refuse, let through: u grows by F = 0.01 per step, so the
    speed of sound (0.577) is passed near step 58; exit 3, rows before it kept."""
    force, dx = 0.01, 0.4e-6
    dt = (1 / 3) * (1.0 - 0.5) * dx**2 / 1.0e-6  # (2.4)
    case = channel_case(ny=16, dx=dx, gradient=force * 1000 * dx / dt**2, steps=1000)
    case["stability"] = {"max_mach": 1000.0}
    case["output"]["series_interval"] = 1
    run = run_case(case, tmp_path)
    assert run.returncode == 3, run.stderr
    result = read_result(run.result)
    assert result.attrs["status"] == "unstable"
    message = result.attrs["message"]
    assert "Mach number above 1" in message and "node (" in message
    step = int(message.split("at step ")[1].split()[0])
    assert 40 <= step <= 70
    assert result.series["step"][-1] == step - 1  # every row before the failure is there
    assert np.all(result.series["max_mach"] <= 1.0)
    assert run.events()[-1]["status"] == "unstable"


def test_max_wall_time_stops_with_exit_4(tmp_path):
    case = channel_case(steps=10**9)
    case["run"]["max_wall_time"] = 1.0
    case["output"]["series_interval"] = 1000
    start = time.monotonic()
    run = run_case(case, tmp_path)
    assert run.returncode == 4, run.stderr
    assert time.monotonic() - start < 30
    result = read_result(run.result)
    assert result.attrs["status"] == "stopped"
    assert "run.max_wall_time reached" in result.attrs["message"]
    assert len(result.series["step"]) > 0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_flushes_and_exits_4(tmp_path, sig):
    """SIGTERM or SIGINT to the solver ranks: rows flushed, status stopped, exit 4."""
    case = channel_case(steps=10**9)
    case["output"]["series_interval"] = 100
    path = write_case(case, tmp_path / "case.yaml")
    output = tmp_path / "case.h5"
    proc = subprocess.Popen(
        ["mpirun", "-n", "2", str(SOLVER), str(path), "-output", str(output)],
        cwd=tmp_path,
        env={**os.environ, **MPI_ENV},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    first = json.loads(proc.stdout.readline())
    assert first["event"] == "start" and first["ranks"] == 2
    progress = json.loads(proc.stdout.readline())  # about one second in
    assert progress["event"] == "progress" and progress["step"] > 0
    ranks = subprocess.run(
        ["pgrep", "-P", str(proc.pid)], capture_output=True, text=True, check=False
    ).stdout.split()
    assert len(ranks) == 2
    for pid in ranks:
        os.kill(int(pid), sig)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 4
    end = json.loads(out.strip().splitlines()[-1])
    assert end["status"] == "stopped"
    result = read_result(output)
    assert result.attrs["status"] == "stopped" and "stopped by a signal" in result.attrs["message"]
    steps = result.series["step"]
    assert steps[-1] == end["step"] >= progress["step"]
    assert math.isfinite(result.series["mean_velocity"][-1])


def progress_lines(run) -> list[dict]:
    return [e for e in run.events() if e["event"] == "progress"]


def test_progress_of_a_length_rule_is_in_l_over_w(tmp_path):
    """Issue 24: a run that stops on L/W reports L/W reached over L/W asked, not the step over an
    estimate of the steps; the last line is the series' last L/W, at a fraction of 1."""
    case = channel_case(length_over_width=0.002)
    case["output"]["series_interval"] = 1
    run = run_case(case, tmp_path, args=("-progress_interval", "0"))
    assert run.returncode == 0, run.stderr
    start = run.events()[0]
    assert (start["rule"], start["reached"], start["asked"]) == ("L_over_W", 0, 0.002)
    lines = progress_lines(run)
    assert len(lines) > 10
    for p in lines:
        assert p["rule"] == "L_over_W" and p["asked"] == 0.002
        assert p["reached"] == p["L_over_W"]
        assert p["fraction"] == pytest.approx(min(1.0, p["reached"] / 0.002), rel=1e-15)
    series = read_result(run.result).series
    assert lines[-1]["reached"] == series["L_over_W"][-1] and lines[-1]["fraction"] == 1.0
    assert lines[-1]["seconds_left"] == 0.0
    fractions = [p["fraction"] for p in lines]
    assert fractions == sorted(fractions)  # the flow accelerates from rest: L/W never falls


def test_progress_follows_the_rule_nearest_its_end(tmp_path):
    """Of run.steps = 400 and run.time = 38 dt (ceil(1e-6 s / dt)), the time rule ends the run:
    the lines follow it, in seconds; with the steps rule alone, in steps."""
    case = channel_case(steps=400)
    case["run"]["time"] = 1.0e-6
    run = run_case(case, tmp_path / "both", args=("-progress_interval", "0"))
    dt = read_result(run.result).lattice["dt"]
    lines = progress_lines(run)
    assert {p["rule"] for p in lines} == {"time"} and lines[-1]["step"] == 38
    for p in lines:
        assert p["asked"] == 1.0e-6 and p["reached"] == pytest.approx(p["step"] * dt, rel=1e-15)
    run = run_case(channel_case(steps=400), tmp_path / "steps", args=("-progress_interval", "0"))
    lines = progress_lines(run)
    assert {p["rule"] for p in lines} == {"steps"}
    assert [p["reached"] for p in lines[:-1]] == [p["step"] for p in lines[:-1]]
    assert [p["fraction"] for p in lines[:3]] == [1 / 400, 2 / 400, 3 / 400]


def test_seconds_left_at_the_recent_pace(tmp_path):
    """At a steady pace the seconds left are the steps left at the seconds per step so far: within
    a factor of 3 of that (a shared machine's pace varies), and 0 at the end."""
    run = run_case(
        channel_case(ny=32, nx=16, nz=16, steps=3000), tmp_path, args=("-progress_interval", "0.05")
    )
    lines = progress_lines(run)
    assert len(lines) > 5, "the run was too quick to pace"
    assert lines[-1]["seconds_left"] == 0.0
    for p in lines[2:-1]:
        per_step = p["wall"] / p["step"]
        expected = per_step * (3000 - p["step"])
        assert expected / 3 <= p["seconds_left"] <= 3 * expected, p
