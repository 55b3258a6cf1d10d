"""Strings the solver prints or stores go through one writer (solver/src/emit.c): a case's name
and file names may hold any character, and every stdout line is still JSON, the -check report too,
and the case kept in the result is YAML that runs again to the same bits."""

from __future__ import annotations

import json
import os
import subprocess

import h5py
import numpy as np
import pytest
import yaml

from conftest import MPI_ENV, SOLVER, channel_case, datasets, run_case

NAMES = [
    'my "quoted" case',
    "back\\slash: colon, {brace} [bracket] # hash & star * ! | > %",
    "tab\there, new\nline, bell \u0007, escape \u001b, delete \u007f",
    "non-ASCII: ünïcödé — 日本語 ✓ 🙂",
    '\'single\' and "double" \\" mixed',
    "what readers take for line breaks: NEL \x85, LS \u2028, PS \u2029, and C1 \x99",
]


def lines_are_json(stdout: str) -> list[dict]:
    events = []
    for line in stdout.splitlines():
        assert line.startswith("{"), line
        events.append(json.loads(line))  # raises on anything that is not JSON
    return events


def stored_case(path) -> str:
    with h5py.File(path, "r") as f:
        text = f.attrs["case"]
    return text.decode() if isinstance(text, bytes) else text


@pytest.mark.parametrize("name", NAMES)
def test_any_name_gives_json_events_and_a_case_that_runs_again(tmp_path, name):
    case = channel_case(nx=4, ny=8, nz=4, steps=40)
    case["name"] = name
    first = run_case(case, tmp_path / "a", ranks=2)
    assert first.returncode == 0, first.stderr
    events = lines_are_json(first.stdout)
    assert events[0]["event"] == "start" and events[0]["name"] == name
    assert events[-1]["event"] == "end" and events[-1]["status"] == "completed"
    text = stored_case(first.result)
    assert yaml.safe_load(text)["name"] == name
    (tmp_path / "b").mkdir()
    stored = tmp_path / "b" / "stored.yaml"
    stored.write_text(text)
    again = run_case(stored, tmp_path / "b", name="stored.yaml")
    assert again.returncode == 0, again.stderr
    assert lines_are_json(again.stdout)[0]["name"] == name
    a, b = datasets(first.result), datasets(again.result)
    assert sorted(a) == sorted(b)
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_check_report_and_refusals_are_json_whatever_the_name(tmp_path):
    case = channel_case(nx=4, ny=8, nz=4, steps=40)
    case["name"] = NAMES[0] + NAMES[2]
    case["lattice"]["tau"] = 0.5  # refused: the message goes through the same writer
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(case))
    proc = subprocess.run(
        [str(SOLVER), str(path), "-check"],
        env={**os.environ, **MPI_ENV},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    report = json.loads(proc.stdout)
    assert report["name"] == case["name"] and not report["ok"] and report["errors"]


def test_bytes_that_are_not_utf8_become_the_replacement_character(tmp_path):
    """A name given on the command line as raw bytes (Latin-1 here) is not UTF-8: each such byte
    comes out as U+FFFD, so the line is still JSON, and the stored case still YAML."""
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(channel_case(nx=4, ny=8, nz=4, steps=20)))
    cmd = [
        bytes(SOLVER),
        bytes(path),
        b"-name",
        "caf\xe9 cr\xe8me".encode("latin-1"),
        b"-output",
        bytes(tmp_path / "r.h5"),
    ]
    proc = subprocess.run(
        cmd, env={**os.environ, **MPI_ENV}, capture_output=True, timeout=60, check=False
    )
    assert proc.returncode == 0, proc.stderr
    start = json.loads(proc.stdout.decode("utf-8").splitlines()[0])
    assert start["name"] == "caf\ufffd cr\ufffdme"
    assert yaml.safe_load(stored_case(tmp_path / "r.h5"))["name"] == "caf\ufffd cr\ufffdme"


def test_a_stop_message_naming_a_quoted_file_is_json(tmp_path):
    """A stopped run's end event names its checkpoint file: with quotes and a backslash in it."""
    case = channel_case(nx=4, ny=8, nz=4, steps=10_000_000)
    case["run"]["max_wall_time"] = 1.0
    case["output"]["checkpoint_file"] = 'check"point\\1.h5'
    run = run_case(case, tmp_path, timeout=120)
    assert run.returncode == 4, run.stderr
    end = lines_are_json(run.stdout)[-1]
    assert end["status"] == "stopped" and end["message"].endswith('checkpoint check"point\\1.h5')
