"""The paper's studies at full scale (cases/paper): each file's -check on one rank, against the
paper's own numbers (Di Vaira et al. 2022: section 2.2 with figures 4 and 5, 2.3 with table 1,
3.1-3.4 with table 2), never against what the solver printed before. The README's cost table is
cost.py's output.

Table 1's moments do not follow from the Weibull parameters printed beside them: recorded here as
an expected failure with the numbers. Beside each P case as printed is a variant whose Weibull
parameters are fitted to table 1's M1 and M2 (cases/paper/fit_weibull.py), held here to those
printed moments. Figure 5's bidisperse validations print only phi, a_L/a_S, phi_S/phi and L/W;
their headers say what else was chosen."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
import subprocess
import sys
from functools import cache
from pathlib import Path
from typing import Any

import pytest
import yaml

from conftest import MPI_ENV, REPO, SOLVER

CASES = REPO / "cases" / "paper"
FILES = sorted(CASES.rglob("*.yaml"))
IDS = [p.relative_to(CASES).as_posix() for p in FILES]
UM = 1e-6

# 2.3: the channel and its lattice, for all of section 3.
W, X, Z, DX = 100e-6, 64e-6, 38e-6, 0.4e-6
LATTICE_3 = (160, 250, 95)  # X / dx, W / dx, Z / dx
DT_E8 = "2.667"  # dt in 1e-8 s, as printed
# 2.2: the monodisperse validation, by its ratios; a = 5.6 dx at the dx of 2.3 (the case's header)
VALIDATION = {"W/a": 44.6, "X/a": 17.1, "Z/a": 11.4, "a/dx": 5.6}
# 2.1, 2.2: contacts as tuned on the validation; 2.1.1: water's viscosity, tau = 1
FRICTION, RESTITUTION, NU, TAU = 0.5, 0.8, 1.0e-6, 1.0
# 2.3: C / c_s <= 0.233 over every run of the paper
MAX_COURANT = 0.233

# Table 1: lambda_1, lambda_2 (um), M1 (um), M2 (um^2), M3, phi_rcp; a in [1, 3.9] um, delta_a = 0.1
TABLE1 = {
    "P1": (0.6, 1.0, "1.58", "0.30", "1.50", "0.672"),
    "P2": (1.0, 1.3, "1.88", "0.41", "0.92", "0.666"),
    "P3": (1.8, 2.0, "2.47", "0.48", "0.17", "0.654"),
    "P2,1": (1.2, 0.9, "1.89", "0.58", "0.9", "0.673"),
    "P2,2": (1.0, 1.7, "1.89", "0.28", "0.78", "0.658"),
}
# Table 2: a_S, a_L (um), N_S, M1 (um), M2 (um^2), M3, phi_rcp
TABLE2 = {
    "B1": ("1.31", "2.68", "0.80", "1.58", "0.30", "1.50", "0.672"),
    "B2": ("1.47", "2.88", "0.71", "1.88", "0.41", "0.92", "0.666"),
    "B3": ("1.83", "3.22", "0.54", "2.47", "0.48", "0.17", "0.654"),
    "B2,1": ("1.40", "3.07", "0.71", "1.89", "0.58", "0.9", "0.673"),
    "B2,2": ("1.53", "2.66", "0.68", "1.89", "0.28", "0.78", "0.658"),
}

# Figure 5 (2.2): a_L/a_S and phi_S/phi as printed, at phi = 0.3 and L/W = 560
FIGURE5 = {"5a": ("3.4", "0.25"), "5b": ("1.9", "0.33")}
FIGURE5_TRAVEL = 560
A_MIN = 1.0e-6  # 2.3: the smallest radius, the figure 5 cases' a_S (their headers)
# The variants of table 1's P cases fitted to its M1, M2, named pN-fitted-phi030-g2.yaml
FITTED = {"p1": "P1", "p2": "P2", "p3": "P3", "p21": "P2,1", "p22": "P2,2"}
FIT_TOLERANCE = 0.005  # -check's M1, M2 against table 1's printed ones

# The runs the paper reports that are cases, as (distribution, phi, G in MPa/m), by section (not
# figure 19's and 20's other distributions at phi >= 0.4, whose G the paper does not give, nor
# figure 29's ten seeds); figure 5's G is the cases' choice (the paper gives none), and the
# fitted variants are 3.1's runs at the M1 and M2 table 1 prints, which 3.1 compares.
STUDIES = {
    "2.2 monodisperse validation": {("mono", 0.4, None)},
    "2.2 bidisperse validations": {(f, 0.3, 2.0) for f in FIGURE5},
    "3.1 distribution": {(p, 0.3, 2.0) for p in TABLE1},
    "3.1 distribution, table 1's M1 and M2": {(f"{p} fitted", 0.3, 2.0) for p in TABLE1},
    "3.2 concentration": {
        ("P2", p, g) for p, g in ((0.2, 1.1), (0.3, 2.0), (0.4, 4.25), (0.5, 10.0), (0.55, 16.0))
    },
    "3.3 inertia": {("P2", 0.3, g) for g in (1.0, 2.0, 3.0)}
    | {("P2", 0.5, g) for g in (3.0, 5.5, 8.0, 10.0)},
    "3.4 bidisperse": {(b, 0.3, 2.0) for b in TABLE2}
    | {("B2", p, g) for p, g in ((0.2, 1.1), (0.4, 4.25), (0.5, 10.0))},
}


def printed(value: float, text: str) -> bool:
    """value rounds to the paper's printed number, to its printed digits."""
    digits = len(text.split(".")[1]) if "." in text else 0
    return round(value, digits) == float(text)


@cache
def case(path: Path) -> dict[str, Any]:
    return yaml.safe_load(path.read_text())


@cache
def check(path: Path, *args: str) -> tuple[int, dict[str, Any]]:
    proc = subprocess.run(
        [str(SOLVER), str(path), "-check", *args],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, **MPI_ENV},
        check=False,
    )
    line = next((s for s in proc.stdout.splitlines() if s.startswith("{")), None)
    assert line is not None, proc.stdout + proc.stderr
    return proc.returncode, json.loads(line)


def distribution(c: dict[str, Any]) -> str:
    """Which of the paper's distributions the case's psd block is, by its numbers."""
    psd = c["particles"]["psd"]
    if psd["type"] == "weibull":
        hits = [
            n
            for n, t in TABLE1.items()
            if math.isclose(psd["shape"], t[0]) and math.isclose(psd["scale"], t[1] * UM)
        ]
        fitted = re.fullmatch(r"paper-(p\d+)-fitted-phi030-g2", c["name"])
        if not hits and fitted:
            hits = [f"{FITTED[fitted.group(1)]} fitted"]
    elif psd["type"] == "species":
        small, large = psd["radius"]
        share = psd["volume_fraction"][0] / sum(psd["volume_fraction"])
        hits = [
            n
            for n, (ratio, phi_s) in FIGURE5.items()
            if math.isclose(large / small, float(ratio)) and math.isclose(share, float(phi_s))
        ]
    elif psd["type"] == "moments":
        m = psd["moments"]
        hits = [
            n
            for n, t in TABLE2.items()
            if all(
                math.isclose(v, float(p) * u)
                for v, p, u in zip(m, t[3:6], (UM, UM**2, 1.0), strict=True)
            )
        ]
    elif psd["type"] == "monodisperse":
        hits = ["mono"]
    else:
        hits = []
    assert len(hits) == 1, f"psd {psd} is none of the paper's distributions"
    return hits[0]


def run_of(c: dict[str, Any]) -> tuple[str, float, float | None]:
    name = distribution(c)
    g = c["fluid"]["pressure_gradient"]
    return name, c["particles"]["volume_fraction"], None if name == "mono" else round(g / 1e6, 4)


def small_radius(m1: float, m2: float, m3: float) -> float:
    """a_S of (3.5) from the moments, in closed form (computed here, not by the solver)."""
    n_s = 0.5 + m3 / (2 * math.sqrt(4 + m3 * m3))
    return m1 - math.sqrt(m2 * (1 - n_s) / n_s)


@pytest.fixture(scope="module", autouse=True)
def _solver(solver: Path) -> None:
    assert solver.exists() and FILES, f"no case under {CASES}"


def test_each_run_here_is_a_case_once():
    runs = [run_of(case(p)) for p in FILES]
    assert len(runs) == len(set(runs)), "a run appears in two files"
    want = set().union(*STUDIES.values())
    assert set(runs) == want, (sorted(want - set(runs)), sorted(set(runs) - want))


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_case_file_states_the_paper(path: Path):
    """The header names the section and figure; the file holds the paper's parameters."""
    text = path.read_text()
    first = text.splitlines()[0]
    assert first.startswith("# The paper's"), first
    assert re.search(r"[Ss]ection (2\.2|3\.[1-4])", text) and re.search(r"figures? \d+", text)
    c = case(path)
    assert c["lattice"] == {"dx": pytest.approx(DX), "tau": TAU}
    assert c["fluid"]["viscosity"] == NU
    assert c["walls"] == {"type": "rough"}  # a_w = a_min: the solver's default, no radius given
    contact = c["particles"]["contact"]
    assert (contact["friction"], contact["restitution"]) == (FRICTION, RESTITUTION)
    travel = FIGURE5_TRAVEL if distribution(c) in FIGURE5 else 1800
    assert c["run"] == {"length_over_width": travel}
    assert c["dem"] == {"substeps": "auto"}
    out = c["output"]
    assert out["checkpoint_interval"] > 0 and out["profile_bins"] > 0
    if distribution(c) == "mono":
        a = c["particles"]["psd"]["radius"]
        assert printed(a / DX, "5.6")
        for key, ratio in (("width", "W/a"), ("length", "X/a"), ("depth", "Z/a")):
            length = c["domain"][key]
            assert printed(length / a, str(VALIDATION[ratio])), (key, length / a)
            assert abs(length / DX - round(length / DX)) < 1e-9
    else:
        d = c["domain"]
        assert (d["length"], d["width"], d["depth"]) == pytest.approx((X, W, Z))
    if c["particles"]["psd"]["type"] == "weibull":
        psd = c["particles"]["psd"]
        got = (psd["min_radius"], psd["max_radius"], psd["radius_step"])
        assert got == pytest.approx((1.0e-6, 3.9e-6, 0.1e-6))


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_check_passes(path: Path):
    code, report = check(path)
    assert code == 0 and report["ok"], report["errors"]
    assert report["warnings"] == []
    assert report["dem_substeps"] == 1  # the paper: dt_DEM = dt
    assert report["mach"] <= MAX_COURANT
    assert report["steps"] > 0


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_lattice_and_time_step(path: Path):
    _, report = check(path)
    lat = report["lattice"]
    if distribution(case(path)) == "mono":
        want = tuple(round(case(path)["domain"][k] / DX) for k in ("length", "width", "depth"))
        assert want == (96, 250, 64)
    else:
        want = LATTICE_3
    assert (lat["nx"], lat["ny"], lat["nz"]) == want
    assert printed(lat["dt"] * 1e8, DT_E8)
    assert lat["dx"] == DX and lat["tau"] == TAU


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_bulk_volume_fraction(path: Path):
    c = case(path)
    _, report = check(path)
    sp = report["species"]
    phi = c["particles"]["volume_fraction"]
    d = c["domain"]
    box = d["length"] * d["width"] * d["depth"]
    half_smallest = 0.5 * 4 / 3 * math.pi * min(sp["radius"]) ** 3 / box
    assert abs(sp["volume_fraction"] - phi) <= half_smallest * (1 + 1e-9)
    assert sum(sp["bulk_volume_fraction"]) == pytest.approx(sp["volume_fraction"], rel=1e-12)
    assert sum(sp["count"]) == report["particle_count"]
    assert phi < sp["phi_rcp"]


def one_file(name: str) -> Path:
    return next(p for p in FILES if distribution(case(p)) == name)


def bidisperse_files() -> list[Path]:
    return [p for p in FILES if distribution(case(p)) in TABLE2]


@pytest.mark.parametrize("path", bidisperse_files(), ids=lambda p: p.relative_to(CASES).as_posix())
def test_bidisperse_against_table2(path: Path):
    name = distribution(case(path))
    a_s, a_l, n_s, m1, m2, m3, rcp = TABLE2[name]
    _, report = check(path)
    sp = report["species"]
    assert len(sp["radius"]) == 2
    assert printed(sp["radius"][0] / UM, a_s) and printed(sp["radius"][1] / UM, a_l), sp["radius"]
    assert printed(sp["count"][0] / report["particle_count"], n_s), sp["count"]
    got = (sp["M1"] / UM, sp["M2"] / UM**2, sp["M3"])
    assert all(printed(v, t) for v, t in zip(got, (m1, m2, m3), strict=True)), got
    assert printed(sp["phi_rcp"], rcp), sp["phi_rcp"]


def test_monodisperse_validation():
    _, report = check(one_file("mono"))
    sp = report["species"]
    assert sp["radius"] == [pytest.approx(VALIDATION["a/dx"] * DX, rel=1e-12)]
    assert printed(sp["phi_rcp"], "0.634")  # (2.13), M2 = 0


def test_p2_resolution():
    """2.3: a_min / dx = 2.5 and a_max / dx = 9.75 for P2 (and every Weibull PSD, 1 to 3.9 um)."""
    _, report = check(one_file("P2"))
    r = report["species"]["radius"]
    dx = report["lattice"]["dx"]
    assert len(r) == 30  # K
    assert min(r) / dx == pytest.approx(2.5, abs=5e-3)
    assert max(r) / dx == pytest.approx(9.75, abs=5e-3)
    assert report["resolution"] == pytest.approx(2.5, abs=5e-3)


def weibull_files() -> list[Path]:
    return [p for p in FILES if case(p)["particles"]["psd"]["type"] == "weibull"]


@pytest.mark.parametrize("path", weibull_files(), ids=lambda p: p.relative_to(CASES).as_posix())
def test_weibull_against_its_formula(path: Path):
    """The number fractions of (2.12) with the file's lambda (table 1's, or the fitted ones),
    shifted to 1 um and cut at 3.9 um, binned at +-delta_a / 2 around each radius (the first bin
    from a_min), computed here."""
    psd = case(path)["particles"]["psd"]
    shape, scale = psd["shape"], psd["scale"]
    _, report = check(path)
    sp = report["species"]
    step, k = 0.1 * UM, 30
    cdf = lambda x: 0.0 if x <= 0 else 1.0 - math.exp(-((x / scale) ** shape))  # noqa: E731
    bins = [cdf((j + 0.5) * step) - cdf((j - 0.5) * step) for j in range(k)]
    want = [b / cdf((k - 0.5) * step) for b in bins]
    n = report["particle_count"]
    for j in range(k):
        assert sp["radius"][j] == pytest.approx(1.0 * UM + j * step, rel=1e-12)
        assert abs(sp["count"][j] - want[j] * n) <= 1.5, j


@pytest.mark.parametrize("name", list(TABLE1))
@pytest.mark.xfail(
    strict=True,
    reason="table 1's M1, M2, M3 and phi_rcp do not follow from its lambda_1, lambda_2 under "
    "the solver's binning (nor any we tried: DESIGN.md 4), e.g. P2's Weibull gives "
    "M1 = 1.96, M2 = 0.57, M3 = 0.76, phi_rcp = 0.669 against 1.88, 0.41, 0.92, 0.666 "
    "(the fitted variants have table 1's M1, M2: test_fitted_variant_against_table1)",
)
def test_weibull_against_table1(name: str):
    m1, m2, m3, rcp = TABLE1[name][2:]
    _, report = check(one_file(name))
    sp = report["species"]
    got = (sp["M1"] / UM, sp["M2"] / UM**2, sp["M3"], sp["phi_rcp"])
    assert [printed(v, t) for v, t in zip(got, (m1, m2, m3, rcp), strict=True)] == [True] * 4, got


@pytest.mark.parametrize("name", list(TABLE1))
def test_fitted_variant_against_table1(name: str):
    """Section 3.1 at table 1's M1 and M2: the variant's -check moments (of the counts it packs)
    within 0.5% of the printed M1 and M2; its header states both table 1's moments and these."""
    m1, m2, m3, rcp = TABLE1[name][2:]
    path = one_file(f"{name} fitted")
    _, report = check(path)
    sp = report["species"]
    got_m1, got_m2 = sp["M1"] / UM, sp["M2"] / UM**2
    assert abs(got_m1 / float(m1) - 1) < FIT_TOLERANCE, (got_m1, m1)
    assert abs(got_m2 / float(m2) - 1) < FIT_TOLERANCE, (got_m2, m2)
    header = " ".join(line[2:] for line in path.read_text().splitlines() if line.startswith("# "))
    assert f"M1, M2, M3, phi_rcp = {m1} um, {m2} um^2, {m3}, {rcp}" in header
    assert f"M1 = {got_m1:.4f} um, M2 = {got_m2:.4f} um^2" in header
    assert f"M3 = {sp['M3']:.3f}, phi_rcp = {sp['phi_rcp']:.4f}" in header


def test_fitted_lambda_are_fit_weibull_output():
    """The variants' lambda are what cases/paper/fit_weibull.py solves for (to the six digits the
    files hold), and its binned M1, M2 at them are table 1's (the solver's are the test above)."""
    spec = importlib.util.spec_from_file_location("fit_weibull", CASES / "fit_weibull.py")
    fit = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = fit  # its dataclass looks its module up there
    spec.loader.exec_module(fit)
    for row in fit.TABLE1:
        name = next(n for n, t in TABLE1.items() if (t[0], t[1]) == (row.shape, row.scale))
        psd = case(one_file(f"{name} fitted"))["particles"]["psd"]
        shape, scale = fit.fit(float(row.m1), float(row.m2), row.shape, row.scale)
        assert psd["shape"] == pytest.approx(shape, abs=5e-7)
        assert psd["scale"] / UM == pytest.approx(scale, abs=5e-7)
        m1, m2, _, _ = fit.moments(fit.fractions(shape, scale))
        assert (m1, m2) == pytest.approx((float(TABLE1[name][2]), float(TABLE1[name][3])), rel=1e-9)


@pytest.mark.parametrize("name", list(TABLE1))
def test_fitted_variant_is_the_printed_case_but_its_lambda(name: str):
    """Only the Weibull parameters (and the name, the result file) differ from the printed case."""
    printed, fitted = case(one_file(name)), case(one_file(f"{name} fitted"))
    strip = lambda c: {  # noqa: E731
        **c,
        "name": None,
        "output": {**c["output"], "file": None},
        "particles": {**c["particles"], "psd": {**c["particles"]["psd"], "shape": 0, "scale": 0}},
    }
    assert strip(printed) == strip(fitted)
    assert fitted["particles"]["psd"]["shape"] != printed["particles"]["psd"]["shape"]


@pytest.mark.parametrize("name", list(FIGURE5))
def test_bidisperse_validation_against_figure5(name: str):
    """Figure 5: a_L/a_S and phi_S/phi as printed (in the counts the solver packs: the large count
    rounds to within half a large sphere, the total to within half a small one), phi = 0.3,
    a_S = a_min = 1 um with the walls' spheres of the same radius, so the lattice reaches their
    centre planes in whole rows: 250 + 2 a_S / dx = 255 across."""
    ratio, share = FIGURE5[name]
    path = one_file(name)
    c = case(path)
    _, report = check(path)
    sp = report["species"]
    a_s, a_l = sp["radius"]
    assert a_s == pytest.approx(A_MIN, rel=1e-12)
    assert a_l / a_s == pytest.approx(float(ratio), rel=1e-12)
    phi = c["particles"]["volume_fraction"]
    assert phi == 0.3
    d = c["domain"]
    half = [
        0.5 * 4 / 3 * math.pi * a**3 / (d["length"] * d["width"] * d["depth"]) for a in (a_s, a_l)
    ]
    assert abs(sp["bulk_volume_fraction"][1] - (1 - float(share)) * phi) <= half[1] * (1 + 1e-9)
    assert abs(sp["bulk_volume_fraction"][0] - float(share) * phi) <= sum(half) * (1 + 1e-9)
    assert sp["bulk_volume_fraction"][0] / phi == pytest.approx(float(share), abs=0.005)
    assert report["ny_lattice"] == LATTICE_3[1] + round(2 * a_s / DX)
    assert c["run"] == {"length_over_width": FIGURE5_TRAVEL}


def test_every_case_reads_in_the_service():
    schema = pytest.importorskip("lbdem.schema")
    for path in FILES:
        schema.read_case_file(path.read_text())


def test_readme_table_is_cost_py_output():
    """cases/README.md's table of the paper's cases is what cases/paper/cost.py prints."""
    spec = importlib.util.spec_from_file_location("paper_cost", CASES / "cost.py")
    cost = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cost)
    rows = []
    for path in FILES:
        _, report = check(path)
        rows.append(cost.row(path, report, cost.MLUPS))
    table = cost.table(rows, cost.MLUPS)
    readme = (REPO / "cases" / "README.md").read_text()
    assert table in readme, "regenerate it: .venv/bin/python cases/paper/cost.py"
