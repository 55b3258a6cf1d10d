"""Mutated cases for the fuzz tests: valid cases of every scene kind, each changed in one to
three places the way a user mistypes (a value in the wrong unit, an extreme or non-finite
number, a wrong type, a key left out or misspelt). Hypothesis draws and shrinks them."""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]

#: CI draws the same cases every time; `make fuzz` sets LBDEM_FUZZ_SEED at random and draws 3000.
#: 120 in make test (200 until test_viscosity's minute had to fit in its 20 minutes).
SEED = int(os.environ.get("LBDEM_FUZZ_SEED", "20261215"))
EXAMPLES = int(os.environ.get("LBDEM_FUZZ_EXAMPLES", "120"))


def replay_hint() -> str:
    return f"replay: make fuzz LBDEM_FUZZ_SEED={SEED} LBDEM_FUZZ_EXAMPLES={EXAMPLES}"


CONTACT = {"young_modulus": 1.0e7, "poisson_ratio": 0.3, "restitution": 0.8, "friction": 0.5}
P2 = {
    "type": "weibull",
    "shape": 1.0,
    "scale": 1.3e-6,
    "min_radius": 1.0e-6,
    "max_radius": 3.9e-6,
    "radius_step": 0.1e-6,
}


def _file(name: str) -> dict[str, Any]:
    return yaml.safe_load((REPO / "cases" / name).read_text())


#: The valid cases the mutations start from: every scene kind and every schema section.
BASES: dict[str, dict[str, Any]] = {
    # clear fluid between smooth walls
    "channel": _file("verification/poiseuille.yaml"),
    # clear fluid in a periodic box, the decaying shear wave
    "shear_wave": _file("verification/shear_wave.yaml"),
    # a dry bidisperse box, random packing, periodic
    "dry_bidisperse": {
        "name": "dry-bidisperse",
        "domain": {"length": 12.0e-6, "width": 12.0e-6, "depth": 12.0e-6},
        "lattice": {"dx": 0.4e-6},
        "walls": {"type": "none"},
        "particles": {
            "density": 2500.0,
            "volume_fraction": 0.3,
            "psd": {
                "type": "bidisperse",
                "small_radius": 1.0e-6,
                "large_radius": 2.0e-6,
                "small_number_fraction": 0.8,
            },
            "contact": dict(CONTACT),
            "gravity": [0.0, -9.81, 0.0],
            "seed": 3,
        },
        "dem": {"dt": 1.0e-10, "substeps": 1},
        "run": {"steps": 200, "max_wall_time": 60.0},
        "output": {"series_interval": 10, "snapshot_interval": 100},
    },
    # two explicit particles colliding between smooth walls
    "dry_explicit": {
        "name": "dry-explicit",
        "domain": {"length": 8.0e-6, "width": 8.0e-6, "depth": 8.0e-6},
        "lattice": {"dx": 0.4e-6},
        "walls": {"type": "smooth"},
        "particles": {
            "density": 1000.0,
            "positions": [2.0e-6, 4.0e-6, 4.0e-6, 1.0e-6, 5.0e-6, 4.0e-6, 4.0e-6, 1.0e-6],
            "velocities": [0.1, 0.0, 0.0, -0.1, 0.0, 0.0],
            "contact": dict(CONTACT),
        },
        "dem": {"dt": 1.0e-10},
        "run": {"time": 2.0e-8},
        "output": {"series_interval": 10},
    },
    # the paper's domain (64 x 100 x 38 um, dx 0.4 um) packed dry with P2 at phi = 0.55
    "paper_p2_055_dry": {
        "name": "paper-p2-055-dry",
        "domain": {"length": 64.0e-6, "width": 100.0e-6, "depth": 38.0e-6},
        "lattice": {"dx": 0.4e-6},
        "walls": {"type": "rough", "sphere_radius": 1.0e-6},
        "particles": {
            "volume_fraction": 0.55,
            "density": 1000.0,
            "psd": dict(P2),
            "contact": dict(CONTACT),
            "packing_iterations": 400000,
        },
        "dem": {"dt": 1.0e-9, "substeps": 1},
        "run": {"steps": 1000},
        "output": {"series_interval": 100, "profile_bins": 25, "checkpoint_interval": 500},
        "stability": {"max_overlap": 0.1, "max_dem_dt_ratio": 0.5},
    },
    # the paper's section 3.1 case: that domain with fluid, P2 at phi = 0.3, G = 2 MPa/m
    "paper_p2_030": {
        "name": "paper-p2-030",
        "domain": {"length": 64.0e-6, "width": 100.0e-6, "depth": 38.0e-6},
        "lattice": {"dx": 0.4e-6, "tau": 1.0},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e6},
        "walls": {"type": "rough"},
        "particles": {
            "volume_fraction": 0.3,
            "density": 1000.0,
            "psd": dict(P2),
            "contact": dict(CONTACT),
            "hydrodynamic_torque": True,
        },
        "dem": {"substeps": "auto"},
        "run": {"length_over_width": 1800, "max_wall_time": 3600.0},
        "output": {
            "series_interval": 200,
            "profile_interval": 2000,
            "profile_bins": 25,
            "snapshot_interval": 100000,
            "checkpoint_interval": 50000,
        },
        "stability": {"max_mach": 0.3, "max_dem_dt_ratio": 0.5, "max_overlap": 0.1},
    },
    # the built-in demo: a suspension between rough walls
    "demo": _file("demo.yaml"),
}

#: Keys a case may hold that the bases leave out, so that mutations reach them too.
EXTRA_KEYS: list[tuple[str, ...]] = [
    ("fluid", "initial", "type"),
    ("fluid", "initial", "amplitude"),
    ("fluid", "initial", "wavenumber"),
    ("walls", "sphere_radius"),
    ("particles", "fixed"),
    ("particles", "packing_iterations"),
    ("particles", "hydrodynamic_radius"),
    ("particles", "psd", "moments"),
    ("dem", "check_exchange"),
    ("dem", "skin"),
    ("output", "checkpoint_file"),
    ("output", "file"),
    ("stability", "max_overlap"),
]

#: Values a mistyped or extreme input can take.
EXTREMES: list[Any] = [
    0,
    0.0,
    -0.0,
    -1,
    -1.0e-6,
    1,
    1.0e-300,
    5.0e-324,
    1.0e-30,
    1.0e-12,
    1.0e12,
    1.0e30,
    1.0e300,
    1.7976931348623157e308,
    -1.0e300,
    2**31 - 1,
    2**31,
    2**32,
    2**53 + 1,
    2**63,
    10**20,
    float("inf"),
    float("-inf"),
    float("nan"),
    True,
    "",
    "auto",
    "rough",
    "12 um",
    "1e-6",
    None,
    [],
    [1.0, 2.0],
    {},
    {"x": 1},
]


def leaf_paths(case: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    paths: list[tuple[str, ...]] = []
    for key, value in case.items():
        if isinstance(value, dict) and value:
            paths += leaf_paths(value, (*prefix, key))
        else:
            paths.append((*prefix, key))
    return paths


def _get(case: dict[str, Any], path: tuple[str, ...]) -> Any:
    node: Any = case
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return node


def _set(case: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    node = case
    for key in path[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[path[-1]] = value


def _delete(case: dict[str, Any], path: tuple[str, ...]) -> None:
    node: Any = case
    for key in path[:-1]:
        node = node.get(key) if isinstance(node, dict) else None
    if isinstance(node, dict):
        node.pop(path[-1], None)


def _scaled(value: Any, power: int) -> Any:
    """A number in another unit: times 10^power (um given as m, MPa as Pa, ...)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, list)):
        return value
    if isinstance(value, list):
        return [_scaled(v, power) for v in value]
    out = value * 10.0**power
    return int(out) if isinstance(value, int) and math.isfinite(out) and abs(out) < 2**63 else out


#: Text a user may put in a name or a value: what a JSON or YAML writer must escape.
STRINGS = [
    'my "quoted" case',
    'back\\slash \\" and: colon',
    "tab\tnew\nline\rreturn",
    "bell \u0007 escape \u001b delete \u007f",
    "ünïcödé — 日本語 🙂",
    "{not: yaml}, [a list], # comment",
    "-check",
    "",
]


@st.composite
def mutation(draw: st.DrawFn, paths: list[tuple[str, ...]]) -> tuple[str, tuple[str, ...], Any]:
    path = draw(st.sampled_from(paths))
    kind = draw(
        st.sampled_from(["extreme", "scale", "number", "int", "delete", "misspell", "string"])
    )
    if kind == "string":  # a name, a file name or any key given text: quotes, controls, non-ASCII
        where = draw(st.sampled_from([("name",), ("output", "file"), path]))
        return kind, where, draw(st.one_of(st.sampled_from(STRINGS), st.text(max_size=40)))
    if kind == "extreme":
        return kind, path, draw(st.sampled_from(EXTREMES))
    if kind == "scale":
        return kind, path, draw(st.sampled_from([-12, -9, -6, -3, -1, 1, 3, 6, 9, 12]))
    if kind == "number":
        return kind, path, draw(st.floats(allow_nan=True, allow_infinity=True))
    if kind == "int":
        return kind, path, draw(st.integers(min_value=-(2**64), max_value=2**64))
    if kind == "misspell":
        return kind, path, draw(st.sampled_from(["_", "s", "X"]))
    return kind, path, None


@st.composite
def mutated_case(draw: st.DrawFn) -> tuple[str, list[Any], dict[str, Any]]:
    """(base name, the mutations, the mutated case)."""
    name = draw(st.sampled_from(sorted(BASES)))
    case = copy.deepcopy(BASES[name])
    paths = leaf_paths(case) + EXTRA_KEYS
    changes = draw(st.lists(mutation(paths), min_size=1, max_size=3))
    for kind, path, value in changes:
        if kind == "delete":
            _delete(case, path)
        elif kind == "scale":
            _set(case, path, _scaled(_get(case, path), value))
        elif kind == "misspell":
            old = _get(case, path)
            _delete(case, path)
            _set(case, (*path[:-1], path[-1] + value), old)
        else:
            _set(case, path, value)
    return name, changes, case


def case_yaml(case: dict[str, Any]) -> str:
    """The YAML a user would write for it (PyYAML writes inf and nan as .inf and .nan)."""
    return yaml.safe_dump(case, sort_keys=False)


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


def strict_json(line: str) -> Any:
    """JSON as RFC 8259 has it: no NaN, Infinity or inf."""
    return json.loads(line, parse_constant=_no_constant)


def check_problems(rc: int, stdout: str, stderr: str) -> list[str]:
    """What is wrong with one ``lbdem CASE -check``: it must exit 0 with a valid report that
    says ok, or exit 2 with a report that says why not; and an ok report must describe a
    lattice and particle counts that fit the integer types the solver uses."""
    if rc not in (0, 2):
        return [f"exit {rc}: {(stderr or stdout).strip()[-800:]}"]
    lines = [s for s in stdout.splitlines() if s.startswith("{")]
    if len(lines) != 1:
        return [f"exit {rc} with {len(lines)} report lines: {stdout[-800:]!r}"]
    try:
        report = strict_json(lines[0])
    except ValueError as exc:
        return [f"exit {rc}: the report is not JSON ({exc}): {lines[0][:800]}"]
    problems = []
    if report.get("ok") is not (rc == 0):
        problems.append(f"exit {rc} with ok = {report.get('ok')}")
    errors = report.get("errors")
    if rc == 2 and not (errors and all(isinstance(e, str) and e.strip() for e in errors)):
        problems.append(f"exit 2 without a message: {errors!r}")
    if rc == 0:
        lattice = report.get("lattice", {})
        nodes = [lattice.get(k) for k in ("nx", "ny", "nz")]
        if not all(isinstance(n, int) and 1 <= n < 2**31 for n in nodes):
            problems.append(f"accepted with lattice {nodes}")
        elif not 1 <= lattice.get("nodes", 0) < 2**31:
            problems.append(f"accepted with {lattice.get('nodes')} nodes")
        for key in ("dx", "dt", "viscosity"):
            if not (isinstance(lattice.get(key), (int, float)) and lattice[key] > 0):
                problems.append(f"accepted with lattice.{key} = {lattice.get(key)}")
        counts = report.get("species", {}).get("count", [])
        if any(not (isinstance(n, int) and 0 <= n < 2**31) for n in counts):
            problems.append(f"accepted with species counts {counts}")
        if "particle_count" in report and not 1 <= report["particle_count"] < 2**31:
            problems.append(f"accepted with {report['particle_count']} particles")
        if not 0 < report.get("memory_bytes", 0):
            problems.append(f"accepted with memory_bytes = {report.get('memory_bytes')}")
        steps = report.get("steps")
        if steps is not None and not 1 <= steps < 2**31:
            problems.append(f"accepted with {steps} steps")
    return problems
