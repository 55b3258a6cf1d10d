"""`make regress` inside the test run: each case of cases/regression agrees with its reference
at the tolerance cases/regression/tolerances.yaml states, and the comparison sees a change of
the physics (tau 0.8 -> 0.81 in the channel)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

REGRESSION = Path(__file__).resolve().parents[2] / "cases" / "regression"
_spec = importlib.util.spec_from_file_location("regress", REGRESSION / "regress.py")
assert _spec and _spec.loader
regress = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(regress)
SPEC, SKIP = regress.manifest()


@pytest.mark.parametrize("name", sorted(SPEC))
def test_case_agrees_with_its_reference(tmp_path, name):
    result, _ = regress.run(name, int(SPEC[name]["ranks"]), tmp_path)
    out = regress.compare(name, result, float(SPEC[name]["rtol"]), SKIP)
    assert out.returncode == 0, out.stdout + out.stderr


def test_a_change_of_the_physics_is_seen(tmp_path):
    case = (REGRESSION / "channel.yaml").read_text()
    assert "  tau: 0.8\n" in case
    changed = tmp_path / "channel.yaml"
    changed.write_text(case.replace("  tau: 0.8\n", "  tau: 0.81\n"))
    result, _ = regress.run("channel", 2, tmp_path, case=changed)
    out = regress.compare("channel", result, float(SPEC["channel"]["rtol"]), SKIP)
    assert out.returncode == 1 and "series/mean_velocity" in out.stdout, out.stdout
