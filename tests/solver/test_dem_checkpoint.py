"""Checkpoints and restart of dry DEM scenes (DESIGN.md principle 6): a dense, frictional,
bidisperse packing falling across y and z subdomains, stopped and continued from its last
checkpoint on another rank count, writes bitwise the result of the run that never stopped."""

from __future__ import annotations

import os
import random
from pathlib import Path

import h5py
import numpy as np
import pytest

from lbdem.results import open_swmr

from conftest import (
    channel_case,
    datasets,
    last_progress_step,
    run_case,
    sigkill_past_step,
    start_run,
    stop_after_first_progress,
)
from dem_cases import DX, dry_case
from dem_cases import falling_case as shared_falling_case

STEPS = 3000
LONG = 20000  # about a second on one core, for the signal and kill tests


def falling_case(steps=STEPS, **output):
    """test_dem_parallel's scene with rows every 70 steps and checkpoints every 500, so the
    checkpoint at 1500 falls between series rows (the largest overlap since the last row goes
    along)."""
    return shared_falling_case(
        steps,
        {
            "series_interval": 70,
            "profile_interval": 250,
            "profile_bins": 12,
            "snapshot_interval": 500,
            **output,
        },
    )


def assert_same_result(a: dict[str, np.ndarray], path: Path) -> None:
    b = datasets(path)
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name].shape == b[name].shape and np.array_equal(a[name], b[name]), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    run = run_case(falling_case(), tmp_path_factory.mktemp("reference"))
    assert run.returncode == 0, run.stderr
    return datasets(run.result)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    run = run_case(falling_case(LONG), tmp_path_factory.mktemp("long"))
    assert run.returncode == 0, run.stderr
    return datasets(run.result)


def test_reference_has_what_the_restart_must_carry(reference):
    """The datasets compared below, and the scene: contacts with friction, and particles that
    cross the 2 x 2 subdomain midplanes (y and z) after the checkpoint at 1500."""
    assert {
        "series/C_j",
        "series/C",
        "series/C_sigma",
        "series/max_overlap",
        "series/kinetic_energy",
        "profiles/phi",
        "profiles/phi_j",
        "snapshots/particles/position",
    } <= set(reference)
    assert (
        list(reference["series/step"][:3]) == [0, 70, 140] and reference["series/step"][-1] == STEPS
    )
    assert list(reference["snapshots/step"]) == [0, 500, 1000, 1500, 2000, 2500, 3000]
    assert reference["series/contacts"].max() >= 10 and reference["series/max_overlap"].max() > 0
    x = reference["snapshots/particles/position"][3:]  # 1500 .. 3000
    for axis, half in ((1, 6e-6), (2, 6e-6)):
        assert np.count_nonzero(np.diff(np.sign(x[:, :, axis] - half), axis=0)) >= 5, axis
    assert np.abs(reference["snapshots/particles/angular_velocity"][-1]).max() > 0  # friction acted


@pytest.mark.parametrize(("first", "second"), [(1, 2), (2, 3), (4, 1)])
def test_restart_continues_bitwise_on_another_rank_count(tmp_path, reference, first, second):
    """Stop at 1700 (rows, profile and snapshot written there too), continue from the checkpoint
    at 1500: the same series, profiles and snapshots as the run that never stopped."""
    case = falling_case(checkpoint_interval=500)
    stopped = run_case(case, tmp_path, ranks=first, args=("-run_steps", "1700"))
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r") as f:
        assert f.attrs["format"] == "lbdem-checkpoint/1" and f.attrs["scene"] == "dry"
        assert f.attrs["step"] == 1500 and f.attrs["particles"] == 95
        p = f["particles"]
        assert list(p["id"][...]) == list(range(95))
        assert p["contacts"][...].sum() == p["contact_key"].shape[0] > 0  # history of every contact
        assert np.abs(p["contact_displacement"][...]).max() > 0  # tangential history (friction)
        assert np.abs(p["force"][...]).max() > 0 and np.abs(p["torque"][...]).max() > 0
        # the positions in DEM units (dx) are those of the reference's snapshot at 1500
        assert np.array_equal(p["position"][...] * DX, reference["snapshots/particles/position"][3])
    resumed = run_case(case, tmp_path, ranks=second, args=("-restart", str(checkpoint)))
    assert resumed.returncode == 0, resumed.stderr
    assert_same_result(reference, resumed.result)
    with h5py.File(resumed.result, "r") as f:
        assert f.attrs["status"] == "completed" and f.attrs["ranks"] == second
        assert np.all(np.diff(f["series/wall_time"][...]) >= 0)  # the clock runs on
    xdmf = (tmp_path / "case.xdmf").read_text()
    assert xdmf.count("<Grid Name=") - 1 == 7 and "case.h5:/snapshots/particles/position" in xdmf


def test_sigterm_writes_a_checkpoint_that_continues_bitwise(tmp_path, long_reference):
    end = stop_after_first_progress(start_run(tmp_path, falling_case(LONG)))
    assert end["status"] == "stopped" and end["message"].endswith(
        "checkpoint " + str(tmp_path / "case.h5.checkpoint.h5")
    )
    if end["step"] >= LONG:
        pytest.skip("the run finished before the signal arrived")
    with h5py.File(tmp_path / "case.h5.checkpoint.h5", "r") as f:
        assert f.attrs["step"] == end["step"]
    with h5py.File(tmp_path / "case.h5", "r") as f:
        assert f["series/step"][-1] == end["step"]  # the stopped run's own last row
    resumed = run_case(
        falling_case(LONG),
        tmp_path,
        ranks=2,
        args=("-restart", str(tmp_path / "case.h5.checkpoint.h5")),
    )
    assert resumed.returncode == 0, resumed.stderr
    assert_same_result(long_reference, resumed.result)


def test_sigkill_at_random_moments_leaves_a_readable_result_and_a_whole_checkpoint(
    tmp_path, long_reference
):
    """Kill -9 at 6 random moments: the result opens as an SWMR reader with every row up to the
    last progress line, each equal to the uninterrupted run; the checkpoint is whole, and the
    last one continues to the same result. Each kill follows the first progress line past a
    random step, so that it lands while the run goes on however fast the machine (a kill at a
    random second, as before, came after the end on a fast one: 20,000 steps take 0.55 s here)."""
    rng = random.Random(20261213)
    steps = list(long_reference["series/step"])
    killed = resumed_runs = 0
    for trial in range(6):
        work = tmp_path / f"kill{trial}"
        work.mkdir()
        proc = start_run(work, falling_case(LONG, checkpoint_interval=1000))
        lines, hit = sigkill_past_step(proc, rng.randrange(200, LONG - 4000))
        killed += hit
        flushed = last_progress_step(lines)
        if not (work / "case.h5").exists():
            assert flushed == 0
            continue
        with open_swmr(work / "case.h5") as f:
            got = f["series/step"][...]
            assert got.size >= flushed // 70 + 1
            assert list(got) == steps[: got.size]
            for name in ("time", "C", "C_sigma", "kinetic_energy", "max_overlap"):
                assert np.array_equal(
                    f["series"][name][: got.size], long_reference["series/" + name][: got.size]
                ), name
        checkpoint = work / "case.h5.checkpoint.h5"
        if checkpoint.exists():  # written to .tmp and renamed: always whole
            with h5py.File(checkpoint, "r") as f:
                assert f.attrs["step"] % 1000 == 0 and f["particles/position"].shape == (95, 3)
            if resumed_runs < 2:
                resumed_runs += 1
                resumed = run_case(falling_case(LONG), work, args=("-restart", str(checkpoint)))
                assert resumed.returncode == 0, resumed.stderr
                assert_same_result(long_reference, resumed.result)
    assert killed >= 4, "most kills must land while the run goes on"
    assert resumed_runs >= 1


def refused(workdir: Path, checkpoint: Path, case) -> str:
    """A restart that must be refused: exit 2, neither the result nor the checkpoint touched."""
    result = workdir / "case.h5"
    before = {p: p.read_bytes() for p in (result, checkpoint) if p.exists()}
    run = run_case(case, workdir, args=("-restart", str(checkpoint)))
    assert run.returncode == 2, run.stderr
    assert {p: p.read_bytes() for p in before} == before, "a refused restart touches nothing"
    assert not (workdir / "case.h5.restart").exists() and not (workdir / "case.h5.new").exists()
    return run.stderr


def test_refuses_damaged_foreign_and_fluid_checkpoints(tmp_path):
    case = falling_case(500, checkpoint_interval=500)
    assert run_case(case, tmp_path).returncode == 0
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    prefix = "lbdem: error: -restart "
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(checkpoint.read_bytes()[:3000])
    assert prefix + f"{damaged}: not an HDF5 file, or damaged" in refused(tmp_path, damaged, case)
    noise = tmp_path / "noise.h5"
    noise.write_bytes(os.urandom(4096))
    assert "not an HDF5 file, or damaged" in refused(tmp_path, noise, case)
    missing = tmp_path / "missing.h5"
    missing.write_bytes(checkpoint.read_bytes())
    with h5py.File(missing, "a") as f:
        del f["particles/contact_key"]
    assert (
        prefix + f"{missing}: damaged: a part of the checkpoint is missing or unreadable"
        in refused(tmp_path, missing, case)
    )
    result = tmp_path / "case.h5"
    assert (
        "not an lbdem checkpoint (format lbdem-result/1, expected lbdem-checkpoint/1)"
        in refused(tmp_path, result, case)
    )
    assert "cannot be read" in refused(tmp_path, tmp_path / "absent.h5", case)
    other_dt = falling_case(500, checkpoint_interval=500)
    other_dt["dem"]["dt"] = 2e-8
    assert (
        "belongs to another case: dem.dt is 1e-08 in the checkpoint, 2e-08 in this case"
        in refused(tmp_path, checkpoint, other_dt)
    )
    other_radius = falling_case(500, checkpoint_interval=500)
    other_radius["particles"]["psd"]["large_radius"] = 1.1e-6
    assert (
        "belongs to another case: largest_radius is 1.1999999999999999e-06 in the checkpoint, "
        "1.1000000000000001e-06 in this case" in refused(tmp_path, checkpoint, other_radius)
    )
    sparser = falling_case(500, checkpoint_interval=500)
    sparser["particles"]["volume_fraction"] = 0.3
    assert "belongs to another case: walls, particles (95 vs 83)" in refused(
        tmp_path, checkpoint, sparser
    )
    # explicit particles: the same count, smallest and largest radius, but the middle one differs
    three = dry_case(
        8e-6,
        8e-6,
        8e-6,
        positions=[
            1.5e-6,
            4e-6,
            4e-6,
            1.0e-6,
            4e-6,
            4e-6,
            4e-6,
            1.1e-6,
            6.5e-6,
            4e-6,
            4e-6,
            1.2e-6,
        ],
    )
    three["output"]["checkpoint_interval"] = 100
    three_dir = tmp_path / "three"
    assert run_case(three, three_dir).returncode == 0
    three["particles"]["positions"][7] = 1.05e-6
    assert (
        "belongs to another case: particle 1 has radius 2.7500000000000004 dx and species 1, "
        "this case gives 2.625 dx and species 1"
        in refused(three_dir, three_dir / "case.h5.checkpoint.h5", three)
    )

    fluid = channel_case(ny=16, nx=4, nz=4, gradient=1.0e5, steps=100)
    fluid["output"].update(checkpoint_interval=100)
    fluid_dir = tmp_path / "fluid"
    assert run_case(fluid, fluid_dir).returncode == 0
    fluid_checkpoint = fluid_dir / "case.h5.checkpoint.h5"
    assert (
        "a checkpoint of a scene with a fluid; this case is a dry DEM scene (particles, no fluid)"
        in refused(tmp_path, fluid_checkpoint, case)
    )
    assert (
        "a checkpoint of a dry DEM scene (particles, no fluid); this case has a fluid"
        in refused(fluid_dir, checkpoint, fluid)
    )


def test_restart_with_rough_walls_and_substeps(tmp_path):
    """Rough walls (fixed wall spheres, rebuilt from the case) and two substeps a step, 3 -> 2
    ranks: the history of wall-sphere contacts (keys -3 - w) goes along, the result is bitwise."""
    case = falling_case(checkpoint_interval=500)
    case["walls"] = {"type": "rough", "sphere_radius": 0.6e-6}
    case["dem"]["substeps"] = 2
    whole = run_case(case, tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    part = tmp_path / "part"
    assert run_case(case, part, ranks=3, args=("-run_steps", "1700")).returncode == 0
    checkpoint = part / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r") as f:
        assert f.attrs["step"] == 1500 and f.attrs["substeps"] == 2
        assert np.count_nonzero(f["particles/contact_key"][...] <= -3) >= 1
    resumed = run_case(case, part, ranks=2, args=("-restart", str(checkpoint)))
    assert resumed.returncode == 0, resumed.stderr
    assert_same_result(datasets(whole.result), resumed.result)
