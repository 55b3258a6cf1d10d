"""Verlet lists with a skin (issue 12): a dense periodic box of frictional spheres in random motion
gives bitwise the same series and snapshots whether its lists are rebuilt every step (no skin) or
only when a particle has moved half the skin, and on 1, 2 and 4 ranks, where particles cross the
subdomain and periodic boundaries and their tangential history goes with them through rebuilds
and migrations."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_case
from dem_cases import dry_case, series, snapshots

BOX = 12e-6
STEPS = 1500


@pytest.fixture(scope="module")
def dense_case(tmp_path_factory):
    """A bidisperse packing at phi = 0.5 given random velocities (explicit particles)."""
    pack = dry_case(
        BOX,
        BOX,
        BOX,
        volume_fraction=0.5,
        seed=5,
        psd={
            "type": "bidisperse",
            "small_radius": 0.8e-6,
            "large_radius": 1.2e-6,
            "small_number_fraction": 0.6,
        },
    )
    pack["run"]["steps"] = 1
    pack["output"] = {"series_interval": 1, "snapshot_interval": 1}
    run = run_case(pack, tmp_path_factory.mktemp("pack"))
    assert run.returncode == 0, run.stderr
    snap = snapshots(run.result)
    x, a = snap["position"][0], snap["radius"]
    v = np.random.default_rng(2).normal(0.0, 0.3, x.shape)
    case = dry_case(
        BOX,
        BOX,
        BOX,
        positions=np.hstack([x, a[:, None]]).ravel().tolist(),
        velocities=v.ravel().tolist(),
        contact={"restitution": 0.8, "friction": 0.5},
    )
    case["dem"]["dt"] = 1e-8
    case["run"]["steps"] = STEPS
    case["output"] = {"series_interval": 25, "snapshot_interval": 300}
    return case


def with_skin(case, skin):
    c = json.loads(json.dumps(case))
    if skin is not None:
        c["dem"]["skin"] = skin
    return c


@pytest.fixture(scope="module")
def runs(tmp_path_factory, dense_case):
    out = {}
    for skin, ranks in [(0.0, 1), (None, 1), (0.3e-6, 1), (None, 2), (None, 4), (0.0, 4)]:
        run = run_case(
            with_skin(dense_case, skin),
            tmp_path_factory.mktemp(f"s{skin}r{ranks}"),
            ranks=ranks,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        end = next(e for e in run.events() if e["event"] == "end")
        out[skin, ranks] = (series(run.result), snapshots(run.result), end["dem_rebuilds"])
    return out


def test_rebuilds_follow_the_skin(runs):
    assert runs[0.0, 1][2] == STEPS + 1  # no skin: every step, and the set-up
    assert 5 <= runs[None, 1][2] < STEPS / 5  # the default skin, a_min / 10
    assert runs[0.3e-6, 1][2] < runs[None, 1][2]


@pytest.mark.parametrize("key", [(None, 1), (0.3e-6, 1), (None, 2), (None, 4), (0.0, 4)])
def test_bitwise_identical_whatever_the_skin_and_the_ranks(runs, key):
    s0, p0, _ = runs[0.0, 1]
    s, p, _ = runs[key]
    for name in s0:
        if name != "wall_time":
            assert np.array_equal(s0[name], s[name]), name
    for name in ("id", "radius", "position", "velocity", "angular_velocity"):
        assert np.array_equal(p0[name], p[name]), name


def test_the_scene_collides_with_friction_and_crosses_boundaries(runs):
    s, p, _ = runs[0.0, 1]
    assert s["contacts"][1:].min() > 10 and s["contacts"].max() > 50  # dense: contacts all along
    assert np.abs(p["angular_velocity"][-1]).max() > 0  # friction acted
    x = p["position"]
    wrapped = np.count_nonzero(np.abs(np.diff(x, axis=0)) > BOX / 2)
    crossed = np.count_nonzero(np.diff(np.sign(x[:, :, 1:] - BOX / 2), axis=0))
    assert wrapped > 10 and crossed > 10, (wrapped, crossed)
    e = s["kinetic_energy"] + s["rotational_energy"] + s["elastic_energy"]
    assert e[-1] < e[0]  # inelastic
