"""The scaled-down cases of cases/scaled (make scaled): each passes -check at the paper's lattice
(dx = 0.4 um, tau = 1, section 2.3) and rough walls of a_w = a_min, with the paper's size
distributions (P2: Weibull lambda = 1, 1.3 um on [1, 3.9] um, table 1; B2: table 2's a_S, a_L,
N_S from P2's moments), well inside the Mach limit, and at a cost that fits the hour of a 2-core
machine their README promises: nodes x steps at most 2.5e10 by -check's estimate of the steps (from
the Krieger-Dougherty viscosity; the runs reached L/W = 40 in 0.6 of it); the two cases took 23
and 29 minutes at once, one core each, on the project's host (cases/scaled/README.md)."""

import json
import os
import subprocess
from pathlib import Path

import pytest
import yaml

from conftest import MPI_ENV, REPO, SOLVER

CASES = REPO / "cases" / "scaled"
DX, TAU = 0.4e-6, 1.0
MAX_UPDATES = 2.5e10


def check(path: Path) -> dict:
    out = subprocess.run(
        [str(SOLVER), str(path), "-check"],
        env={**os.environ, **MPI_ENV},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.parametrize("name", ["p2-phi030-migration", "b2-phi030-segregation"])
def test_scaled_case_checks_at_the_papers_lattice(name):
    case = yaml.safe_load((CASES / f"{name}.yaml").read_text())
    report = check(CASES / f"{name}.yaml")
    assert report["ok"] and not report["warnings"], report
    assert report["lattice"]["dx"] == pytest.approx(DX, rel=1e-12)
    assert report["lattice"]["tau"] == TAU
    assert case["walls"]["type"] == "rough"
    assert report["resolution"] >= 2.5 - 1e-12  # a_min / dx: 1 um (P2), 1.47 um (B2)
    assert report["mach"] < 0.2 * case.get("stability", {}).get("max_mach", 0.3)  # 0.031 of 0.3
    nodes = report["lattice"]["nx"] * report["ny_lattice"] * report["lattice"]["nz"]
    assert nodes * report["steps"] <= MAX_UPDATES
    assert case["particles"]["volume_fraction"] == 0.3


def test_segregation_case_is_the_papers_b2():
    report = check(CASES / "b2-phi030-segregation.yaml")
    sp = report["species"]
    present = [(r, n) for r, n in zip(sp["radius"], sp["number_fraction"], strict=True) if n > 0]
    assert len(present) == 2
    (a_s, n_s), (a_l, _) = sorted(present)
    assert (round(a_s * 1e6, 2), round(a_l * 1e6, 2)) == (1.47, 2.88)  # table 2
    assert abs(n_s - 0.71) <= 1.0 / report["particle_count"]  # table 2's N_S, to one particle


def test_migration_case_is_the_papers_p2():
    psd = yaml.safe_load((CASES / "p2-phi030-migration.yaml").read_text())["particles"]["psd"]
    # table 1: lambda_1, lambda_2 of P2
    assert (psd["type"], psd["shape"], psd["scale"]) == ("weibull", 1.0, 1.3e-6)
    assert (psd["min_radius"], psd["max_radius"], psd["radius_step"]) == (1.0e-6, 3.9e-6, 0.1e-6)


def write_bidisperse(path: Path, L_over_W, C_small, C_large, radius=(2.88e-6, 1.47e-6)) -> Path:
    """A result file with only what cases/scaled/ensemble.py reads, species in the order given."""
    import h5py
    import numpy as np

    C_j = (
        np.column_stack([C_large, C_small])
        if radius[0] > radius[1]
        else np.column_stack([C_small, C_large])
    )
    with h5py.File(path, "w") as f:
        f["species/radius"] = np.asarray(radius)
        f["series/L_over_W"] = np.asarray(L_over_W, dtype=float)
        f["series/C_j"] = C_j
        f["series/C"] = C_j.mean(axis=1)
        f["series/C_sigma"] = 2.0 * np.abs(C_j[:, 0] - C_j[:, 1])  # (3.3) with K = 2
    return path


def test_ensemble_averages_the_signed_segregation_over_seeds(tmp_path):
    """Two runs with a known segregation S = 2 (C_small - C_large): 0 early in both, +0.10 and
    +0.02 late. The ensemble's late mean is 0.06 with standard error std / sqrt(2) = 0.04, and its
    sign says the large particles are nearer the centre whatever the species' order in the file."""
    import sys

    import numpy as np

    sys.path.insert(0, str(CASES))
    import ensemble

    x = np.linspace(0.0, 40.0, 161)
    late = x > 20.0
    runs = []
    for k, s_late in enumerate((0.10, 0.02)):
        C_large = np.full_like(x, 0.20)
        C_small = C_large + np.where(late, s_late / 2.0, 0.0)
        radius = (2.88e-6, 1.47e-6) if k == 0 else (1.47e-6, 2.88e-6)
        runs.append(write_bidisperse(tmp_path / f"seed{k}.h5", x, C_small, C_large, radius))
    assert ensemble.main([str(tmp_path / "out"), *map(str, runs)]) == 0
    q = json.loads((tmp_path / "out" / "summary.json").read_text())["quantities"]
    assert q["S"]["early"][0] == pytest.approx(0.0, abs=1e-15)
    assert q["S"]["late"][0] == pytest.approx(0.06)
    assert q["S"]["late"][1] == pytest.approx(0.04)  # |0.10 - 0.02| / 2: std / sqrt(n) for n = 2
    assert q["C_sigma"]["late"][0] == pytest.approx(0.06)  # all S > 0 here, so C_Sigma = S
    assert q["S"]["change"][0] == pytest.approx(0.06)
    assert (tmp_path / "out" / "ensemble-segregation.png").stat().st_size > 0


def test_ensemble_refuses_a_monodisperse_run(tmp_path):
    import sys

    import h5py
    import numpy as np

    sys.path.insert(0, str(CASES))
    import ensemble

    path = tmp_path / "mono.h5"
    with h5py.File(path, "w") as f:
        f["species/radius"] = np.array([1.0e-6])
    with pytest.raises(
        ValueError, match="species/radius has 1 species; the ensemble needs a bidisperse run"
    ):
        ensemble.read_run(path)
