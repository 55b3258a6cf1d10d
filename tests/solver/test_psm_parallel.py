"""A suspension gives the same bits on any rank count (DESIGN.md principle 3), and continues
bitwise from a checkpoint on another rank count (principle 6): heavy particles driven across the
y and z subdomain boundaries of 2, 3 and 4 ranks, so that spheres straddle subdomains (their force
summed exactly over the ranks that cover them) and change owner, under a pressure gradient."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from conftest import datasets, run_case
from suspension_cases import suspension_case

STEPS = 500
# centres a few hundredths of a micron from the 2 x 2 subdomain midplanes (y, z = 6.4 um)
POSITIONS = [
    1.0e-6, 6.45e-6, 3.0e-6, 1.2e-6,
    5.0e-6, 3.0e-6, 6.45e-6, 1.0e-6,
    3.0e-6, 10.0e-6, 10.0e-6, 1.4e-6,
    6.5e-6, 6.45e-6, 6.45e-6, 1.1e-6,
    2.5e-6, 1.5e-6, 9.0e-6, 1.0e-6,
    6.0e-6, 11.0e-6, 2.0e-6, 1.2e-6,
]  # fmt: skip


def crossing_case(**output):
    case = suspension_case(
        20, 32, 32, POSITIONS, gradient=2.0e5, steps=STEPS, series=10, gravity=[0.0, -1.0e6, -7.0e5]
    )
    case["particles"]["density"] = 2500.0
    case["output"].update({"profile_interval": 100, "snapshot_interval": 100, **output})
    return case


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for ranks in (1, 2, 4):
        run = run_case(
            crossing_case(), tmp_path_factory.mktemp(f"r{ranks}"), ranks=ranks, timeout=300
        )
        assert run.returncode == 0, run.stderr
        out[ranks] = datasets(run.result)
    return out


@pytest.mark.parametrize("ranks", [2, 4])
def test_bitwise_identical_on_2_and_4_ranks(runs, ranks):
    one, many = runs[1], runs[ranks]
    assert sorted(one) == sorted(many)
    for name in one:
        assert np.array_equal(one[name], many[name]), name


def test_particles_crossed_the_subdomain_boundaries(runs):
    d = runs[1]
    x = d["snapshots/particles/position"]
    for axis in (1, 2):
        crossings = np.count_nonzero(np.diff(np.sign(x[:, :, axis] - 6.4e-6), axis=0))
        assert crossings >= 4, (axis, crossings)
    assert np.all(d["series/momentum_error"] < 1e-10)
    assert d["series/hydrodynamic_force_y"][-1] > 0  # the fluid holds the particles back


@pytest.mark.parametrize(("first", "second"), [(2, 3)])
def test_restart_continues_bitwise_on_another_rank_count(tmp_path, runs, first, second):
    """Stop at 400, continue from the checkpoint at 300 on another rank count: every dataset as
    the run that never stopped (fluid populations and particles restored from one file)."""
    case = crossing_case(checkpoint_interval=300)
    stopped = run_case(case, tmp_path, ranks=first, args=("-run_steps", "400"))
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r") as f:
        assert f.attrs["scene"] == "suspension" and f.attrs["step"] == 300
        assert "populations" in f and f["particles/position"].shape == (6, 3)
    resumed = run_case(case, tmp_path, ranks=second, args=("-restart", str(checkpoint)))
    assert resumed.returncode == 0, resumed.stderr
    got = datasets(resumed.result)
    ref = runs[1]
    assert sorted(got) == sorted(ref)
    for name in ref:
        assert np.array_equal(ref[name], got[name]), name


def test_restart_reads_a_checkpoint_from_before_the_internal_mass(tmp_path):
    """A checkpoint without particles/coupling_velocity (solver 0.2) still restarts, with the
    fluid inside each particle taken as moving with it (v_c = v): the run goes on to the step
    count asked. The file cannot give the one step of internal mass due at the restart, so the
    momentum balance carries it from there on: 1.7e-5 of its scale here, against round-off
    (below 1e-10) up to the checkpoint."""
    case = crossing_case(checkpoint_interval=300)
    stopped = run_case(case, tmp_path, args=("-run_steps", "300"))
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = tmp_path / "case.h5.checkpoint.h5"
    with h5py.File(checkpoint, "r+") as f:
        assert f.attrs["step"] == 300
        del f["particles/coupling_velocity"]
    resumed = run_case(case, tmp_path, args=("-restart", str(checkpoint)))
    assert resumed.returncode == 0, resumed.stderr
    with h5py.File(resumed.result, "r") as f:
        step, error = f["series/step"][...], f["series/momentum_error"][...]
    assert step[-1] == STEPS
    assert np.all(error[step <= 300] < 1e-10)
    assert np.all(error[step > 300] < 1e-4)


def test_restart_refuses_a_fluid_checkpoint_for_a_suspension(tmp_path, runs):
    from conftest import channel_case

    fluid = channel_case(nx=20, ny=32, nz=32, walls="none", gradient=2.0e5, steps=20)
    fluid["output"] = {
        "checkpoint_interval": 10,
        "series_interval": 10,
        "profile_interval": 10,
        "profile_bins": 8,
    }
    run = run_case(fluid, tmp_path / "fluid")
    assert run.returncode == 0, run.stderr
    resumed = run_case(
        crossing_case(),
        tmp_path / "s",
        args=("-restart", str(tmp_path / "fluid" / "case.h5.checkpoint.h5")),
    )
    assert resumed.returncode == 2
    assert (
        "a checkpoint of a fluid without particles; this case is a suspension (fluid and particles)"
        in resumed.stderr
    )


def test_fork_changes_the_gradient_friction_and_restitution_from_a_checkpoint(tmp_path, runs):
    """-restart CHECKPOINT -fork takes a changed pressure gradient, friction and restitution (the
    service's POST /jobs/{id}/fork): the rows up to the checkpoint are the parent's, those after
    it are a new run's, whose momentum still balances to round-off (the impulse of the new
    gradient from the fork on). Without -fork the same changes are refused, naming what differs."""
    case = crossing_case(checkpoint_interval=300)
    stopped = run_case(case, tmp_path, args=("-run_steps", "300"))
    assert stopped.returncode == 0, stopped.stderr
    checkpoint = str(tmp_path / "case.h5.checkpoint.h5")
    changed = ("-fluid_pressure_gradient", "4.0e5", "-particles_contact_friction", "0.3",
               "-particles_contact_restitution", "0.5")  # fmt: skip
    refused = run_case(case, tmp_path, args=("-restart", checkpoint, *changed))
    assert refused.returncode == 2 and "the pressure gradient differ" in refused.stderr
    same = run_case(case, tmp_path, args=("-restart", checkpoint, "-fork"))
    assert same.returncode == 0, same.stderr  # -fork with nothing changed: a continuation
    got = datasets(same.result)
    for name in runs[1]:
        assert np.array_equal(runs[1][name], got[name]), name
    fork = run_case(case, tmp_path, args=("-restart", checkpoint, "-fork", *changed))
    assert fork.returncode == 0, fork.stderr
    got, ref = datasets(fork.result), runs[1]
    step = got["series/step"]
    before, after = step <= 300, step > 300
    assert np.array_equal(step, ref["series/step"])
    for name in ("mean_velocity", "hydrodynamic_force_y", "C"):
        assert np.array_equal(got[f"series/{name}"][before], ref[f"series/{name}"][before]), name
    assert np.all(
        got["series/mean_velocity"][after] > ref["series/mean_velocity"][after]
    )  # twice G
    assert np.all(got["series/momentum_error"] < 1e-10)
    with h5py.File(fork.result, "r") as f:
        stored = f.attrs["case"]
    assert "pressure_gradient: 400000" in stored and "friction: 0.29999999999999999" in stored
    no_checkpoint = run_case(case, tmp_path / "alone", args=("-fork",))
    assert (
        no_checkpoint.returncode == 2
        and "-fork: a fork starts from a checkpoint" in no_checkpoint.stderr
    )
