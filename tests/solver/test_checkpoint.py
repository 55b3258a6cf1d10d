"""Crash safety, checkpoints and restart (DESIGN.md principle 6)."""

from __future__ import annotations

import os
import random
import time

import h5py
import numpy as np
import pytest

from lbdem.results import open_swmr

from conftest import (
    channel_case,
    last_progress_step,
    read_result,
    run_case,
    sigkill,
    sigkill_past_step,
    start_run,
    stop_after_first_progress,
)

STEPS = 12000  # about a second of stepping on one core


def case_for(steps=STEPS, **output):
    case = channel_case(ny=16, nx=4, nz=4, gradient=1.0e5, steps=steps)
    case["output"].update(series_interval=10, profile_interval=500, **output)
    return case


def assert_same_run(a, b):
    """Bitwise the same series and profiles, wall time aside."""
    assert set(a.series) == set(b.series)
    for name in a.series:
        if name != "wall_time":
            assert np.array_equal(a.series[name], b.series[name]), name
    for name in a.profiles:
        assert np.array_equal(a.profiles[name], b.profiles[name]), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    run = run_case(case_for(), tmp_path_factory.mktemp("reference"))
    assert run.returncode == 0, run.stderr
    return read_result(run.result)


@pytest.mark.parametrize(
    ("first", "second", "interval"), [(1, 1, 500), (2, 3, 500), (4, 1, 500), (2, 1, 333)]
)
def test_restart_continues_bitwise_on_any_rank_count(tmp_path, reference, first, second, interval):
    """Stop at 1700 with checkpoints every 500, continue from the one at 1500 on another rank
    count: the same series as the run that never stopped (rows after 1500 are dropped). With
    checkpoints every 333 the last is at 1665, after an odd step, where the fluid's populations
    lie where the other half of its AA pattern left them (solver/src/fluid/fluid.c)."""
    case = case_for(checkpoint_interval=interval)
    stopped = run_case(case, tmp_path, ranks=first, args=("-run_steps", "1700"), mpirun=True)
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r") as f:
        assert (
            f.attrs["step"] == 1700 // interval * interval
            and f.attrs["format"] == "lbdem-checkpoint/1"
        )
    resumed = run_case(
        case, tmp_path, ranks=second, args=("-restart", str(checkpoint)), mpirun=True
    )
    assert resumed.returncode == 0, resumed.stderr
    result = read_result(resumed.result)
    assert result.attrs["status"] == "completed" and result.attrs["ranks"] == second
    assert_same_run(reference, result)
    assert np.all(np.diff(result.series["wall_time"]) >= 0)  # the clock runs on across the restart


def test_signal_writes_a_checkpoint_to_continue_from(tmp_path, reference):
    end = stop_after_first_progress(start_run(tmp_path, case_for()))
    assert end["status"] == "stopped" and "checkpoint" in end["message"]
    if end["step"] >= STEPS:
        pytest.skip("the run finished before the signal arrived")
    resumed = run_case(
        case_for(), tmp_path, args=("-restart", str(tmp_path / "case.h5.checkpoint.h5"))
    )
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(reference, read_result(resumed.result))


def test_sigkill_at_random_moments_leaves_every_flushed_row(tmp_path, reference):
    """Kill -9 at 12 random moments. Each time the file opens (as an SWMR reader), holds every
    row up to the last progress line printed (printed after its row was flushed), each row
    equal to the uninterrupted run, and the last checkpoint continues to the same result. Each
    kill follows the first progress line past a random step, so that it lands while the run goes
    on however fast the machine: a kill at a random second (0.2 to 1.2 s, as before) can come
    after the end of a run that ob1's quicker start-up made 0.2 s shorter. Kills during the
    start-up are test_sigkill_during_start_up_never_leaves_an_unreadable_result's."""
    rng = random.Random(20261213)
    ref_steps = list(reference.series["step"])
    killed = 0
    for trial in range(12):
        work = tmp_path / f"kill{trial}"
        work.mkdir()
        proc = start_run(work, case_for(checkpoint_interval=300))
        lines, hit = sigkill_past_step(proc, rng.randrange(10, STEPS - 2000))
        killed += hit
        flushed = last_progress_step(lines)
        if not (work / "case.h5").exists():
            assert flushed == 0
            continue
        with open_swmr(work / "case.h5") as f:
            steps = f["series/step"][...]
            assert steps.size >= flushed // 10
            for name in ("time", "mean_velocity", "L_over_W", "mass_error"):
                values = f["series"][name][: steps.size]
                assert np.array_equal(values, reference.series[name][: steps.size]), name
        assert list(steps) == ref_steps[: steps.size]
        checkpoint = work / "case.h5.checkpoint.h5"
        if checkpoint.exists():  # written atomically: always whole
            resumed = run_case(case_for(), work, args=("-restart", str(checkpoint)))
            assert resumed.returncode == 0, resumed.stderr
            assert_same_run(reference, read_result(resumed.result))
    assert killed >= 6, "most kills must land while the run goes on"


def refused_restart(tmp_path, checkpoint, case=None):
    result = tmp_path / "case.h5"
    before = result.read_bytes() if result.exists() else None
    run = run_case(case or case_for(), tmp_path, args=("-restart", str(checkpoint)))
    assert run.returncode == 2, run.stderr
    assert (result.read_bytes() if result.exists() else None) == before, (
        "a refused restart touches nothing"
    )
    return run.stderr


def test_restart_refuses_damaged_and_foreign_checkpoints(tmp_path):
    good = run_case(case_for(steps=500, checkpoint_interval=500), tmp_path)
    assert good.returncode == 0
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(checkpoint.read_bytes()[:2000])
    assert "-restart " + str(damaged) + ": not an HDF5 file, or damaged" in refused_restart(
        tmp_path, damaged
    )
    noise = tmp_path / "noise.h5"
    noise.write_bytes(os.urandom(4096))
    assert "not an HDF5 file, or damaged" in refused_restart(tmp_path, noise)
    assert "not an lbdem checkpoint (format lbdem-result/1" in refused_restart(
        tmp_path, tmp_path / "case.h5"
    )
    other = case_for()
    other["lattice"]["tau"] = 0.8
    assert "belongs to another case" in refused_restart(tmp_path, checkpoint, other)
    wider = case_for()
    wider["domain"]["width"] = 20 * 0.4e-6
    assert "lattice 4 x 16 x 4, this case has 4 x 20 x 4" in refused_restart(
        tmp_path, checkpoint, wider
    )
    assert "cannot be read" in refused_restart(tmp_path, tmp_path / "absent.h5")


def test_restart_keeps_the_snapshots_taken_before(tmp_path):
    case = case_for(steps=2000, checkpoint_interval=500, snapshot_interval=400)
    whole = run_case(case, tmp_path / "whole")
    assert whole.returncode == 0, whole.stderr
    part = tmp_path / "part"
    assert run_case(case, part, args=("-run_steps", "1300")).returncode == 0
    resumed = run_case(
        case, part, ranks=2, mpirun=True, args=("-restart", str(part / "case.h5.checkpoint.h5"))
    )
    assert resumed.returncode == 0, resumed.stderr
    with h5py.File(whole.result, "r") as a, h5py.File(resumed.result, "r") as b:
        assert list(b["snapshots/step"][...]) == [0, 400, 800, 1200, 1600, 2000]
        for name in ("velocity", "density"):
            assert np.array_equal(
                a["snapshots/fields"][name][...], b["snapshots/fields"][name][...]
            )
    assert "case.h5:/snapshots/fields/velocity" in (part / "case.xdmf").read_text()


def test_sigkill_during_start_up_never_leaves_an_unreadable_result(tmp_path):
    """The result takes its name only once it is in SWMR mode with its whole layout, so a kill
    while the file is made leaves no file, or one that opens."""
    rng = random.Random(7)
    # The start-up's length on this machine now (it grows under load): the kills land in twice it.
    probe = tmp_path / "probe"
    probe.mkdir()
    proc, began = start_run(probe, case_for()), time.monotonic()
    while not (probe / "case.h5").exists() and time.monotonic() - began < 60:
        time.sleep(0.005)
    startup = time.monotonic() - began
    sigkill(proc)
    # A staircase about the moment the file appears, which varies from run to run (the singleton
    # MPI start): a kill that finds no file aims later next time, one that finds it earlier.
    window, opened, trials = startup, 0, 0
    while opened < 3 and trials < 40:  # until 3 kills have landed after the file exists
        trials += 1
        work = tmp_path / f"early{trials}"
        work.mkdir()
        proc = start_run(work, case_for())
        time.sleep(rng.uniform(0.0, 2.0 * window))
        sigkill(proc)
        if (work / "case.h5").exists():
            with open_swmr(work / "case.h5") as f:
                assert f.attrs["format"] == "lbdem-result/1"
                assert f["series/time"].shape[0] - f["series/step"].shape[0] in (
                    0,
                    1,
                )  # step is written last
            opened += 1
            window *= 0.8
        else:
            window *= 1.25
    assert opened >= 3, "some kills must land after the file exists"


def test_restart_without_a_file_is_refused(tmp_path):
    run = run_case(case_for(), tmp_path, args=("-restart",))
    assert run.returncode == 2
    assert "-restart: give the checkpoint file to continue from" in run.stderr
    assert not run.result.exists()
