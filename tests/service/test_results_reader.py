"""The results reader: units, species, case and status against the file; a file read while the
solver writes it, and after the solver was killed with SIGKILL."""

from __future__ import annotations

import math
import os
import random
import signal
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from lbdem.results import (
    WALL_CLOCK_SERIES,
    Result,
    open_swmr,
    read_case,
    read_particle_snapshot,
    read_profile_units,
    read_result,
    read_snapshot_index,
    read_species,
    read_status,
    torn,
)

from result_files import LAYERS, W, X, Z, dry_scene, needs_solver, solve, write_particle_result


def test_synthetic_file_units_species_case_status(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    radius = 1e-6 + 1e-7 * np.arange(3)
    cj = np.array([[0.25, 0.25, 0.25], [0.2, 0.22, 0.3]])
    phi_j = np.full((2, 3, 4), 0.01)
    made = write_particle_result(
        path,
        radius=radius,
        count=np.array([5, 3, 2]),
        cj=cj,
        phi_j=phi_j,
        width=40e-6,
        steps=np.array([0, 10]),
        l_over_w=np.array([0.0, 0.5]),
        status="stopped",
    )
    r = read_result(path)
    # The file has the pre-0.6 attribute ("unit": "m/s"); the reader gives the CF spelling.
    assert r.units == {
        "step": "1",
        "time": "s",
        "L_over_W": "1",
        "mean_velocity": "m s-1",
        "C_j": "1",
        "C": "1",
        "C_sigma": "1",
        "wall_time": "s",
    }
    assert r.profile_units == {"y": "m", "step": "1", "phi": "1", "phi_j": "1"}
    assert read_profile_units(path) == r.profile_units
    assert np.array_equal(r.series["C_j"], cj) and np.array_equal(r.series["C"], made["C"])
    assert r.series["step"].tolist() == [0, 10] and r.profiles["phi"].shape == (2, 4)
    assert np.array_equal(r.profiles["phi"], np.full((2, 4), 0.03))
    sp = r.species
    assert sp is not None
    again = read_species(path)
    assert again is not None and again.keys() == sp.keys()
    assert np.array_equal(sp["radius"], radius) and sp["count"].tolist() == [5, 3, 2]
    assert sp["count"].dtype.kind == "i"
    assert np.array_equal(sp["bulk_volume_fraction"], made["bulk"])
    assert sp["M1"] == pytest.approx((5 * 1.0 + 3 * 1.1 + 2 * 1.2) / 10 * 1e-6, rel=1e-15)
    assert sp["M3"] == 0.5 and sp["phi_rcp"] == 0.66
    assert sp["units"] == {
        "radius": "m",
        "count": "1",
        "number_fraction": "1",
        "bulk_volume_fraction": "1",
        "M1": "m",
        "M2": "m2",  # CF spelling of the pre-0.6 "m^2"
        "M3": "1",
        "phi_rcp": "1",
    }
    # The case as YAML text, 1e-9 without a dot included (YAML 1.1 would read a string).
    assert r.case == made["case"] == read_case(path)
    assert r.case["dem"]["dt"] == 1e-9 and isinstance(r.case["dem"]["dt"], float)
    assert (r.status, r.message) == ("stopped", "stopped 10 steps") == read_status(path)
    assert r.width == 40e-6
    assert r.snapshots == {} and read_snapshot_index(path) == {}
    with pytest.raises(LookupError, match="no particle snapshots"):
        read_particle_snapshot(path)


def test_rows_are_cut_to_what_every_dataset_has(tmp_path: Path) -> None:
    """A row being appended: step (written last) has fewer rows than the others."""
    path = tmp_path / "growing.h5"
    with h5py.File(path, "w") as f:
        f["series/step"] = np.arange(3)
        f["series/C_j"] = np.ones((4, 2))
        f["series/C"] = np.ones(4)
        f["profiles/y"] = np.linspace(0, 1, 5)
        f["profiles/step"] = np.array([0, 2])
        f["profiles/phi"] = np.zeros((3, 5))
        f["profiles/phi_j"] = np.zeros((3, 2, 5))
    r = read_result(path)
    assert {n: a.shape for n, a in r.series.items()} == {"step": (3,), "C_j": (3, 2), "C": (3,)}
    assert {n: a.shape for n, a in r.profiles.items()} == {
        "y": (5,),
        "step": (2,),
        "phi": (2, 5),
        "phi_j": (2, 2, 5),
    }


def recompute_cj(snapshot: dict[str, Any], k: int) -> np.ndarray:
    """(3.1) from the positions: mean of abs(y / W - 1/2) over the particles of each species."""
    y = snapshot["position"][:, 1]
    return np.array([np.mean(np.abs(y[snapshot["species"] == j] / W - 0.5)) for j in range(k)])


@needs_solver
def test_real_dry_dem_result(tmp_path: Path) -> None:
    case = dry_scene(4, speed=0.3, profile_interval=2, profile_bins=20, snapshot_interval=2)
    path, _ = solve(case, tmp_path)
    r = read_result(path)
    with h5py.File(path, "r") as f:
        for name, ds in f["series"].items():
            assert r.units[name] == ds.attrs["units"]
            assert np.array_equal(r.series[name], ds[...]), name
        assert set(r.series) == set(f["series"])
        for name, ds in f["profiles"].items():
            assert r.profile_units[name] == ds.attrs["units"]
            assert np.array_equal(r.profiles[name], ds[...]), name
        assert r.species is not None
        for name, ds in f["species"].items():
            assert np.array_equal(r.species[name], ds[...]), name
        for name, value in f["species"].attrs.items():
            assert name == "attribute_units" or r.species[name] == value, name
        assert r.attributes["lattice"]["nx"] == f["lattice"].attrs["nx"] == 24
    # Seven layers of nine: 27 spheres of 1 um, 9 of 1.2 um, 27 of 1.6 um.
    sp = r.species
    assert sp is not None
    assert np.allclose(sp["radius"], [1.0e-6, 1.2e-6, 1.6e-6], rtol=1e-15, atol=0)
    assert sp["count"].tolist() == [27, 9, 27]
    assert sp["M1"] == pytest.approx((27 * 1.0 + 9 * 1.2 + 27 * 1.6) / 63 * 1e-6, rel=1e-14)
    volume = 4 / 3 * math.pi * np.array([27 * 1.0**3, 9 * 1.2**3, 27 * 1.6**3]) * 1e-18
    assert sp["bulk_volume_fraction"] == pytest.approx(volume / (X * W * Z), rel=1e-12)
    assert sp["units"]["radius"] == "m" and sp["units"]["M2"] == "m2"
    assert r.units["C_j"] == "1" and r.units["time"] == "s" and r.units["kinetic_energy"] == "J"
    assert r.units["momentum_x"] == "kg m s-1" and r.profile_units["y"] == "m"
    # The resolved case: the positions round-trip exactly, dt (1e-10 in the file) is a float.
    assert r.case["particles"]["positions"] == case["particles"]["positions"]
    assert r.case["dem"]["dt"] == 1e-10 and r.case["domain"]["width"] == W == r.width
    assert r.status == "completed" and r.message == "completed 4 steps of 63 particles"
    assert r.snapshots["step"].tolist() == [0, 2, 4]
    assert r.snapshots["datasets"]["particles/position"] == (3, 63, 3)
    assert r.snapshots["units"]["particles/velocity"] == "m s-1"  # CF (UDUNITS) spelling
    assert r.series["step"].tolist() == [0, 1, 2, 3, 4]
    for step in (0, 2, 4):
        snap = read_particle_snapshot(path, step)
        assert snap["step"] == step and snap["id"].tolist() == list(range(63))
        assert snap["position"].shape == (63, 3) and snap["radius"].shape == (63,)
        row = r.series["step"].tolist().index(step)
        assert np.allclose(r.series["C_j"][row], recompute_cj(snap, 3), rtol=0, atol=1e-12)
    assert read_particle_snapshot(path)["step"] == 4
    y0 = [y for y, _ in LAYERS]
    assert read_particle_snapshot(path, 0)["position"][::9, 1] == pytest.approx(y0, rel=1e-15)


def _consistent(r: Any) -> int:
    """Rows of a read of a running dry scene (a row every step from 0), checked whole."""
    n = len(r.series["step"])
    assert all(len(a) == n for a in r.series.values())
    assert np.array_equal(r.series["step"], np.arange(n))
    assert r.series["C_j"].shape == (n, 3)
    assert np.all(np.isfinite(r.series["C"])) and np.all(np.isfinite(r.series["C_j"]))
    if r.profiles:
        rows = len(r.profiles["step"])
        assert r.profiles["phi"].shape == (rows, 20) and r.profiles["phi_j"].shape == (rows, 3, 20)
        assert np.array_equal(r.profiles["step"], (np.arange(rows) + 1) * 50)
    return n


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory: pytest.TempPathFactory) -> Result:
    """The scene run to its end (3000 steps), to hold the killed runs' rows against."""
    path, _ = solve(DRY_RUN(3000), tmp_path_factory.mktemp("reference"))
    return read_result(path)


def DRY_RUN(steps: int) -> dict[str, Any]:  # noqa: N802 (a case factory, named as a constant)
    return dry_scene(steps, speed=0.3, profile_interval=50, profile_bins=20)


@needs_solver
@pytest.mark.parametrize("kill_at", [0, 300, 1500])
def test_read_while_the_solver_writes_and_after_sigkill(
    tmp_path: Path, uninterrupted: Result, kill_at: int
) -> None:
    """Read the file over and over while the solver appends a row every step, then SIGKILL it
    once it has ``kill_at`` rows (and a random few milliseconds more), and read it again."""
    path, proc = solve(DRY_RUN(10**7), tmp_path, wait=False)
    counts: list[int] = []
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            try:
                r = read_result(path)
            except OSError:  # not there yet, or its first bytes are not
                assert not counts, "a file once readable must stay readable"
                time.sleep(0.005)
                continue
            assert r.status == "running"
            counts.append(_consistent(r) if "step" in r.series else 0)
            if counts[-1] >= kill_at and (kill_at == 0 or len(counts) >= 5):
                break
        time.sleep(random.Random(kill_at).uniform(0, 0.02))
        assert proc.poll() is None, "the run ended before it was killed"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert counts and counts == sorted(counts) and counts[-1] >= kill_at
    if kill_at:
        assert counts[-1] > counts[0]  # it saw the file grow
    began = time.monotonic()
    try:
        killed = read_result(path)  # the writer's SWMR flag stays set: an SWMR read opens it
    except (OSError, KeyError) as error:
        # The kill tore an object header the writer was updating (a write cut short at a page
        # boundary): one dataset's checksum never comes right. The reader must say so within
        # its retries' second, not wait out HDF5's own retries (hours; a CI run, 2026-12-21).
        assert torn(error), error
        assert time.monotonic() - began < 5
        return
    assert killed.status == "running"
    n = _consistent(killed)
    assert n >= counts[-1]
    # Every row flushed before the kill is the row of the uninterrupted run (wall time aside).
    ref = uninterrupted
    rows = min(n, len(ref.series["step"]))
    assert rows >= kill_at
    for name, values in ref.series.items():
        if name not in WALL_CLOCK_SERIES:
            assert np.array_equal(killed.series[name][:rows], values[:rows]), name
    prof = min(len(killed.profiles["step"]), len(ref.profiles["step"]) - 1)  # ref's last: its end
    assert prof >= kill_at // 50
    for name in ("step", "phi", "phi_j"):
        assert np.array_equal(killed.profiles[name][:prof], ref.profiles[name][:prof]), name


def test_a_read_that_meets_the_writer_mid_flush_is_read_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """HDF5 errors (what a read meeting the writer mid-flush raises) are retried 0.1, 0.2, 0.3
    and 0.4 s apart, five reads in all, then the last error stands; a missing file is not."""
    from lbdem import results

    path = tmp_path / "r.h5"
    with h5py.File(path, "w") as f:
        f.attrs["status"] = "running"
    waits: list[float] = []
    monkeypatch.setattr(results._read.retry, "sleep", waits.append)
    reads: list[int] = []

    def flaky(f: h5py.File) -> str:
        reads.append(len(reads) + 1)
        if len(reads) < 3:
            raise OSError(f"read {len(reads)}: mid-flush")
        return str(f.attrs["status"])

    assert results._read(path, flaky) == "running"
    assert reads == [1, 2, 3] and waits == pytest.approx([0.1, 0.2])

    reads.clear()
    waits.clear()

    def broken(_: h5py.File) -> None:
        reads.append(len(reads) + 1)
        raise KeyError(f"read {len(reads)}")

    with pytest.raises(KeyError, match="read 5"):
        results._read(path, broken)
    assert reads == [1, 2, 3, 4, 5] and waits == pytest.approx([0.1, 0.2, 0.3, 0.4])

    reads.clear()
    waits.clear()
    with pytest.raises(FileNotFoundError):
        results.read_status(tmp_path / "not-there.h5")
    assert waits == []


def test_a_header_the_kill_tore_is_refused_within_a_second() -> None:
    """tests/service/data/torn-by-sigkill.h5: the result of a dry run killed at row 1917
    in a CI run (2026-12-21), whose series/momentum_x header the kill tore. With HDF5's default
    SWMR retries (100, the waits doubling up to an hour) the read never came back; bounded, the
    reader raises the checksum error after its own second of retries, and reads the rest."""
    path = Path(__file__).parent / "data" / "torn-by-sigkill.h5"
    began = time.monotonic()
    with pytest.raises(KeyError) as error:
        read_result(path)
    assert torn(error.value) and time.monotonic() - began < 5
    with open_swmr(path) as f:  # the other datasets read whole
        assert f["series/step"].shape == (1917,) and f["series/kinetic_energy"][-1] > 0
