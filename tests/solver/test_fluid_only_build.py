"""solver/build/fluid-only/lbdem, bench/fluid.py's clear-fluid baseline: the same sources with the
PSM's pass and covered nodes compiled out of the fluid's step (-DLBDEM_FLUID_ONLY). It must give
a clear fluid the very bits of the full build, and refuse a suspension before it writes anything."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import MPI_ENV, REPO, channel_case, read_result, run_case, write_case

FLUID_ONLY = REPO / "solver" / "build" / "fluid-only" / "lbdem"


@pytest.fixture(scope="module")
def fluid_only(solver) -> Path:
    assert solver.exists()  # the full build, which the fluid-only one is held to
    build = subprocess.run(
        ["make", "-C", str(REPO / "solver"), "-j2", "build/fluid-only/lbdem"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert build.returncode == 0, build.stdout[-2000:] + build.stderr[-2000:]
    return FLUID_ONLY


def run_fluid_only(
    binary: Path, case: dict | Path, workdir: Path
) -> subprocess.CompletedProcess[str]:
    workdir.mkdir(parents=True, exist_ok=True)
    path = case if isinstance(case, Path) else write_case(case, workdir / "case.yaml")
    cmd = [str(binary), str(path), "-output", str(workdir / "case.h5")]
    return subprocess.run(
        cmd,
        cwd=workdir,
        env={**os.environ, **MPI_ENV},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_a_clear_fluid_gets_the_full_builds_bits(tmp_path, fluid_only):
    case = channel_case(ny=16, nx=13, nz=6, steps=300)  # rows of 13: the end of a row off a line
    full = run_case(case, tmp_path / "full")
    assert full.returncode == 0, full.stderr
    alone = run_fluid_only(fluid_only, case, tmp_path / "alone")
    assert alone.returncode == 0, alone.stderr
    a, b = read_result(full.result), read_result(tmp_path / "alone" / "case.h5")
    for name in set(a.series) - {"wall_time"}:
        assert np.array_equal(a.series[name], b.series[name]), name
    for name in a.profiles:
        assert np.array_equal(a.profiles[name], b.profiles[name]), name


def test_a_suspension_is_refused_before_anything_is_written(tmp_path, fluid_only):
    work = tmp_path / "suspension"
    proc = run_fluid_only(fluid_only, REPO / "cases" / "regression" / "suspension.yaml", work)
    assert proc.returncode == 2, proc.stderr
    assert "fluid and particles: this build of lbdem (LBDEM_FLUID_ONLY" in proc.stderr
    assert "run solver/build/lbdem" in proc.stderr
    assert not (work / "case.h5").exists()
