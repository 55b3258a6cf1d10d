"""The coverage a particle takes from the step before (solver/PSM.md "Coverage in time"): the map
reuses a particle's entries while its centre, rounded to dx / 256, and its radii stay the same,
which are the entries it would compute. So reusing them changes no bit against computing every
one afresh (-psm_reuse_coverage false), and most of a slow suspension's coverage is reused."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import datasets, read_result, run_case
from suspension_cases import dense_suspension

STEPS = 100


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for label, ranks, args in (
        ("reused", 1, ()),
        ("afresh", 1, ("-psm_reuse_coverage", "false")),
        ("reused on 3 ranks", 3, ()),
    ):
        run = run_case(
            dense_suspension(steps=STEPS),
            tmp_path_factory.mktemp(label.replace(" ", "-")),
            ranks=ranks,
            args=args,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        out[label] = run.result
    return out


@pytest.mark.parametrize("label", ["afresh", "reused on 3 ranks"])
def test_reused_coverage_gives_the_same_bits(runs, label):
    reused, other = datasets(runs["reused"]), datasets(runs[label])
    assert sorted(reused) == sorted(other)
    for name in reused:
        assert np.array_equal(reused[name], other[name]), name


def test_most_coverage_is_reused(runs):
    """The particles of this suspension move 1.7e-3 dx a step along x (and 1e-5 across), so a
    centre rounded to dx / 256 changes about every 2.3 steps: 1 - 256 x 1.7e-3 = 0.57 of the
    coverage is reused (0.570 measured; the run is deterministic). Computed afresh, none."""
    reused = read_result(runs["reused"]).timing["psm_coverage_reused"]
    assert 0.45 < reused < 0.7, reused
    assert read_result(runs["afresh"]).timing["psm_coverage_reused"] == 0.0
