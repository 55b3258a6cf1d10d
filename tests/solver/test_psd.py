"""Size distributions (paper section 2.3 and 3.4): the bidisperse equivalents of Table 2 solved from
the Table 1 moments by (3.5), Weibull discretisation against an independent computation, counts
that fill the bulk volume fraction, the moments of what was built, and the refusals."""

from __future__ import annotations

import math

import pytest

from dem_cases import check, dry_case

REFUSED = 2
# Table 1 moments (um, um^2, 1) and Table 2 of the paper: a_S, a_L, N_S, phi_rcp
TABLE = {
    "B1": ((1.58, 0.30, 1.50), (1.31, 2.68, 0.80, 0.672)),
    "B2": ((1.88, 0.41, 0.92), (1.47, 2.88, 0.71, 0.666)),
    "B3": ((2.47, 0.48, 0.17), (1.83, 3.22, 0.54, 0.654)),
    "B2,1": ((1.89, 0.58, 0.90), (1.40, 3.07, 0.71, 0.673)),
    "B2,2": ((1.89, 0.28, 0.78), (1.53, 2.66, 0.68, 0.658)),
}
BIG = 400e-6  # a box big enough that counts round at the 1e-6 level (only -check runs)


def psd_case(psd, phi=0.3, size=BIG):
    case = dry_case(size, size, size, walls="rough", volume_fraction=phi, psd=psd)
    case["lattice"]["dx"] = 2.0e-6  # a dry scene's DMDA of 200^3 nodes, not 1000^3 (24 GB)
    return case


@pytest.mark.parametrize("name", list(TABLE))
def test_table2_from_table1_moments(tmp_path, name):
    (m1, m2, m3), (a_s, a_l, n_s, rcp) = TABLE[name]
    code, report, err = check(
        psd_case({"type": "moments", "moments": [m1 * 1e-6, m2 * 1e-12, m3]}), tmp_path
    )
    assert code == 0, err
    sp = report["species"]
    assert round(sp["radius"][0] * 1e6, 2) == a_s
    assert round(sp["radius"][1] * 1e6, 2) == a_l
    assert round(sp["number_fraction"][0], 2) == n_s
    assert round(sp["phi_rcp"], 3) == rcp
    # the moments of what was built match Table 1 to its printed digits
    assert round(sp["M1"] * 1e6, 2) == m1
    assert round(sp["M2"] * 1e12, 2) == m2
    assert round(sp["M3"], 2) == m3


def test_weibull_discretisation_counts_and_moments(tmp_path):
    """The paper's P2 (shape 1, scale 1.3 um, 1 to 3.9 um in 0.1 um: K = 30), against a direct
    computation of the shifted, truncated, binned Weibull (2.12) and of the moments (2.13)."""
    shape, scale, amin, step, k = 1.0, 1.3e-6, 1.0e-6, 0.1e-6, 30
    size, phi = 100e-6, 0.3
    case = psd_case(
        {
            "type": "weibull",
            "shape": shape,
            "scale": scale,
            "min_radius": amin,
            "max_radius": 3.9e-6,
            "radius_step": step,
        },
        phi,
        size,
    )
    code, report, err = check(case, tmp_path)
    assert code == 0, err
    sp = report["species"]
    assert len(sp["radius"]) == k
    cdf = lambda x: 0.0 if x <= 0 else 1.0 - math.exp(-((x / scale) ** shape))  # noqa: E731
    want = [
        (cdf((j + 0.5) * step) - cdf((j - 0.5) * step)) / cdf((k - 0.5) * step) for j in range(k)
    ]
    counts = sp["count"]
    n = sum(counts)
    assert n == report["particle_count"]
    for j in range(k):
        assert sp["radius"][j] == pytest.approx(amin + j * step, rel=1e-12)
        assert (
            abs(counts[j] - want[j] * n) <= 1.5
        )  # rounding, with the volume error carried down the species
    vol = [4 / 3 * math.pi * a**3 for a in sp["radius"]]
    built = sum(c * v for c, v in zip(counts, vol, strict=True))
    assert abs(built - phi * size**3) <= 0.5 * vol[0] * (
        1 + 1e-9
    )  # the target, to half a smallest particle
    m1 = sum(c * a for c, a in zip(counts, sp["radius"], strict=True)) / n
    m2 = sum(c * (a - m1) ** 2 for c, a in zip(counts, sp["radius"], strict=True)) / n
    m3 = sum(c * (a - m1) ** 3 for c, a in zip(counts, sp["radius"], strict=True)) / n / m2**1.5
    assert sp["M1"] == pytest.approx(m1, rel=1e-12)
    assert sp["M2"] == pytest.approx(m2, rel=1e-10)
    assert sp["M3"] == pytest.approx(m3, rel=1e-9)
    assert sp["phi_rcp"] == pytest.approx(
        0.634 + 0.0658 * math.sqrt(m2) / m1 + 0.0857 * m2 * m3 / m1**2, rel=1e-12
    )
    assert sum(sp["bulk_volume_fraction"]) == pytest.approx(built / size**3, rel=1e-12)


def test_species_by_volume_fraction(tmp_path):
    radii, phis = [1.0e-6, 2.0e-6], [0.25, 0.75]
    code, report, err = check(
        psd_case({"type": "species", "radius": radii, "volume_fraction": phis}, 0.4, 200e-6),
        tmp_path,
    )
    assert code == 0, err
    bvf = report["species"]["bulk_volume_fraction"]
    assert bvf[1] / sum(bvf) == pytest.approx(0.75, abs=2e-4)
    assert sum(bvf) == pytest.approx(0.4, abs=1e-6)


def test_bidisperse_and_monodisperse(tmp_path):
    code, report, _ = check(
        psd_case(
            {
                "type": "bidisperse",
                "small_radius": 1.47e-6,
                "large_radius": 2.88e-6,
                "small_number_fraction": 0.71,
            }
        ),
        tmp_path,
    )
    assert code == 0
    assert report["species"]["number_fraction"][0] == pytest.approx(0.71, abs=1e-5)
    code, report, _ = check(psd_case({"type": "monodisperse", "radius": 1.5e-6}), tmp_path)
    assert code == 0
    assert report["species"]["phi_rcp"] == pytest.approx(0.634)
    assert report["species"]["M2"] == 0


def refusal(tmp_path, case, ranks=1):
    code, report, err = check(case, tmp_path, ranks)
    assert code == REFUSED, report
    assert not report["ok"]
    return "\n".join(report["errors"])


def test_phi_at_or_above_rcp_is_refused(tmp_path):
    msg = refusal(
        tmp_path, psd_case({"type": "monodisperse", "radius": 1.5e-6}, phi=0.64, size=60e-6)
    )
    assert "particles.volume_fraction = 0.64" in msg and "phi_rcp = 0.6340" in msg


@pytest.mark.parametrize(
    ("psd", "text"),
    [
        (
            {
                "type": "weibull",
                "shape": -1.0,
                "scale": 1.3e-6,
                "min_radius": 1e-6,
                "max_radius": 3.9e-6,
                "radius_step": 0.1e-6,
            },
            "particles.psd.shape = -1: must be positive",
        ),
        (
            {
                "type": "weibull",
                "shape": 1.0,
                "scale": 1.3e-6,
                "min_radius": 1e-6,
                "max_radius": 0.5e-6,
                "radius_step": 0.1e-6,
            },
            "particles.psd.max_radius = 5e-07: must exceed particles.psd.min_radius = 1e-06",
        ),
        (
            {
                "type": "weibull",
                "shape": 1.0,
                "scale": 1.3e-6,
                "min_radius": 1e-6,
                "max_radius": 3.9e-6,
                "radius_step": 0.07e-6,
            },
            "particles.psd.radius_step = 7e-08: max_radius - min_radius",
        ),
        (
            {"type": "species", "radius": [1e-6, 2e-6], "number_fraction": [0.5, 0.6]},
            "number_fraction: the fractions sum to 1.1, not 1",
        ),
        (
            {"type": "species", "radius": [2e-6, 1e-6], "number_fraction": [0.5, 0.5]},
            "radii must be positive and increasing",
        ),
        (
            {
                "type": "bidisperse",
                "small_radius": 1e-6,
                "large_radius": 2e-6,
                "small_number_fraction": 1.5,
            },
            "small_number_fraction = 1.5: must lie strictly between 0 and 1",
        ),
        (
            {"type": "moments", "moments": [1e-6, 1e-12, 0.0]},
            "no bidisperse distribution with positive radii has these moments",
        ),
        (
            {"type": "moments", "moments": [1e-6, -1e-12, 0.0]},
            "M2 = -1e-12: the variance must be positive",
        ),
    ],
)
def test_bad_distribution_parameters(tmp_path, psd, text):
    assert text in refusal(tmp_path, psd_case(psd, size=60e-6))


def test_unknown_particle_key_and_dry_scene_keys(tmp_path):
    case = psd_case({"type": "monodisperse", "radius": 1.5e-6}, size=60e-6)
    case["particles"]["colour"] = "red"
    assert "particles_colour = red: unknown key" in refusal(tmp_path, case)
    case = psd_case({"type": "monodisperse", "radius": 1.5e-6}, size=60e-6)
    case["particles"]["hydrodynamic_torque"] = True
    assert "particles.hydrodynamic_torque = true: a dry scene has no fluid" in refusal(
        tmp_path, case
    )
