"""The case's key table (solver/src/case/keys.c, printed by `lbdem -keys`) drives reading, the
range refusals, the resolved case and cases/README.md's key reference: each is held to it here."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
from pathlib import Path

import h5py
import pytest
import yaml

from conftest import MPI_ENV, REPO, SOLVER

CASES = REPO / "cases"


def load_keys_script():
    spec = importlib.util.spec_from_file_location("keys_script", CASES / "keys.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def table() -> list[dict]:
    return load_keys_script().keys(SOLVER)


def check(case: Path, *args: str) -> dict:
    proc = subprocess.run(
        [str(SOLVER), str(case), "-check", *args],
        env={**os.environ, **MPI_ENV},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode in (0, 2), proc.stderr
    return json.loads(proc.stdout)


def test_the_readme_key_reference_is_the_table(table):
    script = load_keys_script()
    text = (CASES / "README.md").read_text()
    start, end = text.index(script.BEGIN), text.index(script.END) + len(script.END)
    assert text[start:end] == script.reference(table), "run python3 cases/keys.py"


def test_every_key_once_with_its_parts(table):
    names = [k["key"] for k in table]
    assert len(names) == len(set(names)) and len(names) > 50
    for k in table:
        assert k["help"] and k["type"] in {
            "real",
            "int",
            "bool",
            "string",
            "choice",
            "real list",
        }
        assert k["required"] or k["default"] is not None or k["default_text"], k["key"]
        assert k["type"] != "choice" or k["choices"], k["key"]


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> dict[str, Path]:
    """A case of each scene the table names, each -check ok as it is."""
    folder = tmp_path_factory.mktemp("bases")
    demo = yaml.safe_load((CASES / "demo.yaml").read_text())  # a suspension: rough walls, a Weibull
    bidisperse = yaml.safe_load((CASES / "regression" / "suspension.yaml").read_text())
    files = {
        "suspension": demo,
        "bidisperse": bidisperse,
        "dry": yaml.safe_load((CASES / "regression" / "dry_packing.yaml").read_text()),
        "shear_wave": yaml.safe_load((CASES / "verification" / "shear_wave.yaml").read_text()),
    }
    paths = {}
    for name, case in files.items():
        paths[name] = folder / f"{name}.yaml"
        paths[name].write_text(yaml.safe_dump(case))
        report = check(paths[name])
        assert report["ok"], (name, report["errors"])
    return paths


def base_for(k: dict) -> str:
    if k["scene"] == "shear wave":
        return "shear_wave"
    if k["scene"] == "dry scene":
        return "dry"
    if k["key"].startswith(("particles.psd.small", "particles.psd.large")):
        return "bidisperse"
    return "suspension"


def outside(k: dict) -> list[float]:
    """Values just beyond each bound the table states."""
    step = 1 if k["type"] == "int" else 0.25
    values = []
    if k["min"] is not None:
        values.append(k["min"] if k["min_exclusive"] else k["min"] - step)
    if k["max"] is not None:
        values.append(k["max"] if k["max_exclusive"] else k["max"] + step)
    return values


def inside(k: dict) -> list[float]:
    """Values on or just within each bound."""
    step = 1 if k["type"] == "int" else 1e-3
    values = []
    if k["min"] is not None:
        values.append(k["min"] + step if k["min_exclusive"] else k["min"])
    if k["max"] is not None:
        values.append(k["max"] - step if k["max_exclusive"] else k["max"])
    return values


def text(k: dict, v: float) -> str:
    return str(int(v)) if k["type"] == "int" else f"{v:g}"


def bound_words(k: dict) -> list[tuple[str, ...]]:
    """What the limit's words must hold: each bound's number, or positive / negative for a 0
    minimum."""
    words = []
    if k["min"] is not None:
        words.append(
            ("positive", "negative", "between 0 ", "(0, ", "[0, ")
            if k["min"] == 0
            else (f"{k['min']:g}",)
        )
    if k["max"] is not None:
        words.append((f"{k['max']:g}",))
    return words


LIMITED = ("real", "int")


def test_each_bound_refuses_beyond_it_and_takes_what_is_within(table, bases):
    """For every number key with limits: a value beyond a bound is refused naming the key, the
    value and the limit; one on an inclusive bound or just within an exclusive one is not."""
    tried = 0
    for k in table:
        if k["type"] not in LIMITED or (k["min"] is None and k["max"] is None):
            continue
        option = "-" + k["key"].replace(".", "_")
        base = bases[base_for(k)]
        for v in outside(k):
            report = check(base, option, text(k, v))
            want = f"{k['key']} = {text(k, v)}: {k['limit']}"
            assert want in report["errors"], (want, report["errors"])
            assert all(any(w in k["limit"] for w in alt) for alt in bound_words(k)), k["limit"]
            tried += 1
        for v in inside(k):
            report = check(base, option, text(k, v))
            mine = [e for e in report["errors"] if e.startswith(f"{k['key']} = {text(k, v)}: must")]
            assert not mine, mine
    assert tried > 35


def test_dem_substeps_takes_auto_and_refuses_other_names(table, bases):
    row = next(k for k in table if k["key"] == "dem.substeps")
    assert row["choices"] == ["auto"]
    assert check(bases["suspension"], "-dem_substeps", "auto")["ok"]
    assert (
        "dem.substeps = 0: must be at least 1, or auto"
        in check(bases["suspension"], "-dem_substeps", "0")["errors"]
    )


def flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in d.items():
        if isinstance(value, dict):
            out.update(flat(value, prefix + key + "."))
        else:
            out[prefix + key] = value
    return out


def test_the_stored_case_is_the_checked_inputs(tmp_path, table, bases):
    """The resolved YAML in the result (the emitter's nesting) parses to the -check report's
    inputs (the same table through the JSON writer), every key the scene reads in it."""
    result = tmp_path / "r.h5"
    proc = subprocess.run(
        [
            str(SOLVER),
            str(bases["bidisperse"]),
            "-output",
            str(result),
            "-run_steps",
            "2",
        ],
        env={**os.environ, **MPI_ENV},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    with h5py.File(result) as f:
        stored = flat(yaml.safe_load(f.attrs["case"]))
    inputs = check(bases["bidisperse"], "-output", str(result), "-run_steps", "2")["inputs"]
    psd = {k for k in stored if k.startswith("particles.psd.")}
    assert psd == {
        "particles.psd.type",
        "particles.psd.radius",
        "particles.psd.number_fraction",
    }
    assert (
        stored["particles.psd.type"] == "species" and inputs["particles.psd.type"] == "bidisperse"
    )
    assert stored["particles.psd.radius"] == [1.0e-6, 1.6e-6]
    assert stored["particles.psd.number_fraction"] == [0.6, 0.4]
    rest = {k: v for k, v in stored.items() if k not in psd}
    assert rest == {k: v for k, v in inputs.items() if k != "particles.psd.type"}
    assert inputs["dem.substeps"] >= 1 and inputs["dem.skin"] == pytest.approx(
        1.0e-7, rel=1e-15
    )  # auto, a_min / 10
    scenes = {
        "any",
        "fluid",
        "particles",
        "suspension",
        "packing",
        "rough walls",
    }  # this base's
    absent = {
        "run.length_over_width",
        "run.time",
        "run.max_wall_time",
        "particles.positions",
        "particles.velocities",
    }
    want = {
        k["key"]
        for k in table
        if k["stored"] and k["scene"] in scenes and not k["key"].startswith("particles.psd.")
    }
    assert want - absent == set(rest)


def test_the_case_is_split_by_job():
    """solver/src/case: each file under 400 lines, each function at most 80, and the resolved
    case written by the emitter, not by editing YAML text."""
    from test_layering import SRC, function_lengths

    for path in sorted((SRC / "case").glob("*.c")):
        assert len(path.read_text().splitlines()) < 400, path.name
        assert max(function_lengths(path).values()) <= 80, (
            path.name,
            function_lengths(path),
        )
    report = (SRC / "case" / "report.c").read_text()
    assert "strstr" not in report and "memmove" not in report
