"""The paper's views: radius bins against a hand computation, the plotted lines against the
series they come from, views of missing data, and ``lbdem plot``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lbdem.plots import (
    PlotUnavailable,
    bin_means,
    bin_sums,
    bins_over_length,
    concentration_profile,
    dispersion,
    figure,
    radius_bins,
    segregation,
    size_bins,
    velocity_profile,
)
from lbdem.results import read_particle_snapshot, read_result

from result_files import (
    W,
    X,
    Z,
    dry_scene,
    needs_solver,
    solve,
    write_fluid_result,
    write_particle_result,
)

# Six species 1.0 .. 1.5 um (built as the solver would: 1e-6 + j 1e-7, so 1.4 um lies a hair
# off the 0.4 um bin edge), 100 particles in the first bin and 10 in the second.
RADIUS = 1e-6 + 1e-7 * np.arange(6)
COUNT = np.array([40, 30, 20, 10, 6, 4])
CJ = np.array(
    [
        [0.25, 0.25, 0.25, 0.25, 0.25, 0.25],
        [0.24, 0.23, 0.22, 0.21, 0.30, 0.30],
        [0.20, 0.22, 0.25, 0.30, 0.35, 0.40],
    ]
)
# By hand, the last row: bin 1.0-1.3 um (40 .2 + 30 .22 + 20 .25 + 10 .3) / 100 = 0.226,
# bin 1.4-1.5 um (6 .35 + 4 .4) / 10 = 0.37; mean radii 1.10 and 1.44 um, medians 1.1 and 1.4.
HAND_LAST = [0.226, 0.37]
HAND_ROW1 = [(40 * 0.24 + 30 * 0.23 + 20 * 0.22 + 10 * 0.21) / 100, 0.30]
L_OVER_W = np.array([0.0, 900.0, 1800.0])


@pytest.fixture
def particles(tmp_path: Path) -> tuple[Path, dict[str, Any], np.ndarray]:
    """A suspension-like file: three rows, profiles of 5 bins at every row."""
    rng = np.random.default_rng(3)
    phi_j = rng.uniform(0, 0.02, (3, 6, 5))
    velocity = np.array([[1.0, 3.0, 4.0, 3.0, 1.0]]) * np.array([[1.0], [1.5], [2.0]]) * 0.01
    path = tmp_path / "p.h5"
    made = write_particle_result(
        path,
        radius=RADIUS,
        count=COUNT,
        cj=CJ,
        phi_j=phi_j,
        width=40e-6,
        steps=np.array([0, 1000, 2000]),
        l_over_w=L_OVER_W,
        velocity=velocity,
    )
    return path, made, phi_j


def test_radius_bins_by_hand() -> None:
    bins = radius_bins(RADIUS, COUNT, 0.4e-6)
    assert [b.species for b in bins] == [(0, 1, 2, 3), (4, 5)]
    assert [b.count for b in bins] == [100, 10]
    assert [b.mean_radius for b in bins] == pytest.approx([1.10e-6, 1.44e-6], rel=1e-14)
    assert [b.median_radius for b in bins] == pytest.approx([1.1e-6, 1.4e-6], rel=1e-14)
    assert [b.label for b in bins] == ["1–1.3 µm", "1.4–1.5 µm"]
    assert [b.lower for b in bins] == pytest.approx([1.0e-6, 1.4e-6], rel=1e-14)
    assert bin_means(CJ[-1], bins) == pytest.approx(HAND_LAST, abs=1e-15)
    assert bin_means(CJ, bins)[1] == pytest.approx(HAND_ROW1, abs=1e-15)
    # 0.2 um bins: pairs; an empty species leaves its bin out; one species per bin of 0.1 um.
    pairs = radius_bins(RADIUS, np.array([40, 30, 0, 0, 6, 4]), 0.2e-6)
    assert [b.species for b in pairs] == [(0, 1), (4, 5)]
    assert [b.species for b in radius_bins(RADIUS, COUNT, 0.1e-6)] == [(j,) for j in range(6)]
    assert bin_means(CJ[-1], radius_bins(RADIUS, COUNT, 0.1e-6)) == pytest.approx(CJ[-1])
    phi_j = np.arange(2 * 6 * 3, dtype=float).reshape(2, 6, 3)
    summed = bin_sums(phi_j, bins)
    assert summed.shape == (2, 2, 3)
    assert np.array_equal(summed[:, 0], phi_j[:, :4].sum(axis=1))
    assert np.array_equal(summed[:, 1], phi_j[:, 4:].sum(axis=1))
    with pytest.raises(ValueError, match="must be positive"):
        radius_bins(RADIUS, COUNT, 0.0)


def test_size_bins_against_the_hand_computation(particles: Any) -> None:
    path, made, _ = particles
    line = size_bins(path).axes[0].lines[0].get_xydata()
    assert line[:, 0] == pytest.approx([1.10, 1.44], rel=1e-14)  # um
    assert line[:, 1] == pytest.approx(HAND_LAST, abs=1e-15)
    median = size_bins(path, radius="median").axes[0].lines[0].get_xydata()
    assert median[:, 0] == pytest.approx([1.1, 1.4], rel=1e-14)
    for at in (850.0, 1000.0):  # the row nearest L/W = at: the middle one
        row1 = size_bins(path, at=at).axes[0].lines[0].get_xydata()
        assert row1[:, 1] == pytest.approx(HAND_ROW1, abs=1e-15)
    first = size_bins(path, step=0).axes[0].lines
    assert first[0].get_xydata()[:, 1] == pytest.approx([0.25, 0.25], abs=1e-15)
    assert first[1].get_ydata()[0] == pytest.approx(made["C"][0])  # the C line
    ax = size_bins(path, 0.2e-6, step=2000).axes[0]
    # 0.2 um: (40 .2 + 30 .22) / 70, (20 .25 + 10 .3) / 30, (6 .35 + 4 .4) / 10
    assert ax.lines[0].get_ydata() == pytest.approx([14.6 / 70, 8 / 30, 0.37], abs=1e-15)
    assert ax.get_xlabel() == r"mean radius of the bin's particles $\langle a \rangle$ (µm)"
    assert ax.get_ylabel() == "$C_j$"
    assert ax.get_title() == "$C_j$ in 0.2 µm radius bins, L/W = 1800 (step 2000)"
    with pytest.raises(PlotUnavailable, match="no row at step 5"):
        size_bins(path, step=5)


def test_series_views_plot_the_series(particles: Any) -> None:
    path, made, _ = particles
    r = read_result(path)
    ax = dispersion(r).axes[0]
    assert np.array_equal(ax.lines[0].get_xydata(), np.column_stack([L_OVER_W, made["C"]]))
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$L/W$", "$C$")
    ax = segregation(r).axes[0]
    assert np.array_equal(ax.lines[0].get_xydata(), np.column_stack([L_OVER_W, made["C_sigma"]]))
    assert made["C_sigma"][0] == 0 and made["C_sigma"][-1] > 0
    assert ax.get_ylabel() == r"$C_\Sigma$"
    ax = bins_over_length(r).axes[0]
    lines = ax.lines
    assert [line.get_label() for line in lines] == ["1–1.3 µm", "1.4–1.5 µm", "$C$"]
    assert np.array_equal(lines[0].get_xdata(), L_OVER_W)
    assert lines[0].get_ydata() == pytest.approx([0.25, HAND_ROW1[0], HAND_LAST[0]], abs=1e-15)
    assert lines[1].get_ydata() == pytest.approx([0.25, HAND_ROW1[1], HAND_LAST[1]], abs=1e-15)
    assert np.array_equal(lines[2].get_xydata(), np.column_stack([L_OVER_W, made["C"]]))
    # Any other series against L/W, under its own name and unit.
    ax = figure(path, "mean_velocity").axes[0]
    assert np.array_equal(ax.lines[0].get_xydata(), np.column_stack([L_OVER_W, [0.02] * 3]))
    assert ax.get_ylabel() == "mean_velocity (m s$^{-1}$)"
    assert np.array_equal(figure(path, "C").axes[0].lines[0].get_ydata(), made["C"])


def test_profiles_across_the_channel(particles: Any) -> None:
    path, made, phi_j = particles
    y = made["y"] / 40e-6
    assert y == pytest.approx([0.1, 0.3, 0.5, 0.7, 0.9])
    ax = concentration_profile(path).axes[0]
    assert len(ax.lines) == 3  # every row (up to five)
    for row, line in enumerate(ax.lines):
        assert np.array_equal(line.get_xydata(), np.column_stack([y, phi_j[row].sum(axis=0)]))
    assert [line.get_label() for line in ax.lines][-1] == "L/W = 1800 (step 2000)"
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$y/W$", r"solid fraction $\phi$")
    ax = concentration_profile(path, width=0.4e-6, step=1000).axes[0]
    assert [line.get_label() for line in ax.lines] == [
        r"$\phi$ (all species)",
        "1–1.3 µm",
        "1.4–1.5 µm",
    ]
    assert np.array_equal(ax.lines[0].get_ydata(), phi_j[1].sum(axis=0))
    assert ax.lines[1].get_ydata() == pytest.approx(phi_j[1, :4].sum(axis=0), rel=1e-15)
    assert ax.lines[2].get_ydata() == pytest.approx(phi_j[1, 4:].sum(axis=0), rel=1e-15)
    # u_x over <u>: the series' mean velocity (0.02 m/s) at each row's step.
    ax = velocity_profile(path).axes[0]
    u = np.array([1.0, 3.0, 4.0, 3.0, 1.0]) * 0.01
    for row, line in enumerate(ax.lines):
        assert line.get_xydata() == pytest.approx(np.column_stack([y, u * (1 + row / 2) / 0.02]))
    assert ax.get_ylabel() == r"$u_x / \langle u \rangle$"
    ax = velocity_profile(path, at=1700, normalise=False).axes[0]
    assert len(ax.lines) == 1 and ax.lines[0].get_ydata() == pytest.approx(2 * u)
    assert ax.get_ylabel() == "$u_x$ (m s$^{-1}$)"


def test_fluid_velocity_profile_is_the_parabola(tmp_path: Path) -> None:
    path = tmp_path / "f.h5"
    write_fluid_result(path, width=3.2e-6, steps=np.array([10, 20, 30, 40, 50, 60, 70]))
    ax = velocity_profile(path).axes[0]
    y = (np.arange(8) + 0.5) / 8
    # Five of seven rows, the first and the last included; L/W is the sum of 0.01 k.
    assert [line.get_label() for line in ax.lines] == [
        "L/W = 0.01 (step 10)",
        "L/W = 0.06 (step 30)",
        "L/W = 0.1 (step 40)",
        "L/W = 0.15 (step 50)",
        "L/W = 0.28 (step 70)",
    ]
    for line in ax.lines:
        assert line.get_xydata() == pytest.approx(np.column_stack([y, 6 * y * (1 - y)]), rel=1e-14)


def test_views_name_what_is_missing(tmp_path: Path) -> None:
    fluid = tmp_path / "f.h5"
    write_fluid_result(fluid, width=3.2e-6, steps=np.array([10, 20]))
    expected = {
        dispersion: "the result has no series 'C' (dispersion needs particles)",
        size_bins: "the result has no series 'C_j' (size bins need particles)",
        bins_over_length: "the result has no series 'C_j' (size bins need particles)",
        segregation: "the result has no series 'C_sigma' "
        "(segregation needs particles of two species or more)",
        concentration_profile: "the result has no profile 'phi' (a scene without particles)",
    }
    for view, message in expected.items():
        with pytest.raises(PlotUnavailable) as err:
            view(fluid)
        assert str(err.value) == message
    one = tmp_path / "one.h5"
    write_particle_result(
        one,
        radius=np.array([1e-6]),
        count=np.array([12]),
        cj=np.array([[0.25], [0.2]]),
        phi_j=np.zeros((2, 1, 4)),
        width=40e-6,
        steps=np.array([0, 1]),
    )
    with pytest.raises(PlotUnavailable) as err:
        segregation(one)
    assert str(err.value) == (
        "the result has no series 'C_sigma': segregation needs two species or more, "
        "this result has 1"
    )
    with pytest.raises(PlotUnavailable) as err:
        velocity_profile(one)
    assert str(err.value) == "the result has no profile 'velocity' (a scene without fluid)"
    with pytest.raises(PlotUnavailable) as err:
        size_bins(one, at=3.0)
    assert "no series 'L_over_W' to choose a row by L/W (give a step instead)" in str(err.value)
    # A dry scene has no L/W: its views run against time.
    ax = dispersion(one).axes[0]
    assert ax.get_xlabel() == "time $t$ (s)"
    assert np.array_equal(ax.lines[0].get_xydata(), [[0.0, 0.25], [1e-9, 0.2]])


def lbdem(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "lbdem.cli", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=60, check=False)


def test_lbdem_plot_writes_every_view_the_file_has(particles: Any, tmp_path: Path) -> None:
    path, _, _ = particles
    out = tmp_path / "plots"
    r = lbdem("plot", str(path), "--out", str(out), "--bin-width", "0.2e-6", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    views = [
        "dispersion",
        "size_bins",
        "bins_over_length",
        "segregation",
        "velocity_profile",
        "concentration_profile",
        "mean_velocity",
    ]
    assert r.stdout.splitlines() == [str(out / f"p-{v}.png") for v in views]
    assert r.stderr == ""
    for v in views:
        assert (out / f"p-{v}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fluid = tmp_path / "f.h5"
    write_fluid_result(fluid, width=3.2e-6, steps=np.array([10, 20]))
    r = lbdem("plot", str(fluid), "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [str(out / f"f-{v}.png") for v in views[4:7:2]]
    skipped = [line.split(": ")[1] for line in r.stderr.splitlines()]
    assert skipped == [f"skipped {v}" for v in views[:4] + views[5:6]]
    r = lbdem("plot", str(fluid), "--kind", "segregation", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr == (
        "lbdem: error: segregation: the result has no series 'C_sigma' "
        "(segregation needs particles of two species or more)\n"
    )
    r = lbdem("plot", str(tmp_path / "missing.h5"), cwd=tmp_path)
    assert r.returncode == 2 and "missing.h5" in r.stderr


@needs_solver
def test_size_bins_of_a_real_dry_dem_result(tmp_path: Path) -> None:
    """Three species (1.0, 1.2, 1.6 um): 0.4 um bins hold 1.0 + 1.2 and 1.6."""
    case = dry_scene(4, speed=0.3, profile_interval=2, profile_bins=20, snapshot_interval=2)
    path, _ = solve(case, tmp_path)
    r = read_result(path)
    # At step 0, by hand: 1.0 um layers at y = 3, 15, 37 um and 1.2 um at 33 um, nine spheres
    # each, W = 40 um: (9 (0.425 + 0.125 + 0.425) + 9 0.325) / 36 = 0.325 at (27 + 9 1.2) / 36
    # = 1.05 um; 1.6 um at 9, 21, 27 um: (0.275 + 0.025 + 0.175) / 3.
    line = size_bins(r, step=0).axes[0].lines[0].get_xydata()
    assert line[:, 0] == pytest.approx([1.05, 1.6], rel=1e-14)
    assert line[:, 1] == pytest.approx([0.325, 0.475 / 3], abs=1e-12)
    # At every snapshot: the mean of abs(y / W - 1/2) over each bin's particles.
    for step in (0, 2, 4):
        snap = read_particle_snapshot(path, step)
        d = np.abs(snap["position"][:, 1] / W - 0.5)
        small = snap["radius"] < 1.4e-6
        by_hand = [d[small].mean(), d[~small].mean()]
        got = size_bins(r, step=step).axes[0].lines[0].get_ydata()
        assert got == pytest.approx(by_hand, abs=1e-12)
    over = bins_over_length(r).axes[0]
    assert np.array_equal(over.lines[0].get_xdata(), r.series["time"])
    assert over.get_xlabel() == "time $t$ (s)"
    # phi of each bin averages over the channel to the bin's bulk volume fraction.
    ax = concentration_profile(r, width=0.4e-6).axes[0]
    assert ax.get_title() == "Solid fraction across the channel, step 4, t = 4e-10 s"
    small_bulk = 4 / 3 * np.pi * (27 * 1.0**3 + 9 * 1.2**3) * 1e-18 / (X * W * Z)
    large_bulk = 4 / 3 * np.pi * 27 * 1.6**3 * 1e-18 / (X * W * Z)
    assert np.mean(ax.lines[1].get_ydata()) == pytest.approx(small_bulk, rel=1e-10)
    assert np.mean(ax.lines[2].get_ydata()) == pytest.approx(large_bulk, rel=1e-10)
    assert np.array_equal(ax.lines[0].get_ydata(), r.profiles["phi"][-1])


def write_study_aggregate(path: Path, with_s: bool) -> dict[str, dict[str, np.ndarray]]:
    """A study aggregate in the layout studies.aggregate writes (cases/README.md, Studies): two
    axis points, C and C_sigma at both, S at the first only when with_s."""
    import h5py

    lw = np.linspace(0.0, 40.0, 21)
    made: dict[str, dict[str, np.ndarray]] = {}
    with h5py.File(path, "w") as f:
        f.attrs.update({"format": "lbdem-study-1", "name": "sweep", "members_included": 5,
                        "members_total": 6})  # fmt: skip
        f.create_dataset("L_over_W", data=lw)
        for p, (label, n) in enumerate((("G=2e6", 3), ("G=4e6", 2))):
            g = f.create_group(f"points/{p}")
            g.attrs.update({"label": label, "n": n, "seeds": "[1, 2, 3]"})
            for q in ("C", "C_sigma", "S") if with_s and p == 0 else ("C", "C_sigma"):
                mean = 0.25 - 0.001 * (p + 1) * lw + (0.01 if q != "C" else 0.0)
                half = np.full_like(lw, 0.005 * (p + 1))
                for name, data in (("mean", mean), ("lower", mean - half), ("upper", mean + half)):
                    g.create_dataset(f"{q}/{name}", data=data)
                made[f"{p}/{q}"] = {"mean": mean, "lower": mean - half, "upper": mean + half}
    return made


def test_a_study_plots_each_point_with_its_band(tmp_path: Path) -> None:
    """Issue 23: C, C_sigma and S of a study against L/W, one line per axis point (its mean)
    and its 95% band shaded between the file's lower and upper bounds."""
    from lbdem.study_plots import is_study, study_figure

    path = tmp_path / "study.h5"
    made = write_study_aggregate(path, with_s=True)
    assert is_study(path) and not is_study(tmp_path / "missing.h5")
    lw = np.linspace(0.0, 40.0, 21)
    for q, points in (("C", 2), ("C_sigma", 2), ("S", 1)):
        ax = study_figure(path, q).axes[0]
        assert len(ax.lines) == points == len(ax.collections), q
        for p, (line, band) in enumerate(zip(ax.lines, ax.collections, strict=True)):
            np.testing.assert_array_equal(line.get_xdata(), lw)
            np.testing.assert_array_equal(line.get_ydata(), made[f"{p}/{q}"]["mean"])
            y = band.get_paths()[0].vertices[:, 1]
            assert y.min() == pytest.approx(made[f"{p}/{q}"]["lower"].min(), abs=1e-15)
            assert y.max() == pytest.approx(made[f"{p}/{q}"]["upper"].max(), abs=1e-15)
        assert [t.get_text() for t in ax.get_legend().get_texts()][:1] == ["G=2e6 (n = 3)"]
    one = tmp_path / "one-species.h5"
    write_study_aggregate(one, with_s=False)
    with pytest.raises(PlotUnavailable, match="S needs two species"):
        study_figure(one, "S")


def test_lbdem_plot_draws_a_studys_views(tmp_path: Path) -> None:
    write_study_aggregate(tmp_path / "study.h5", with_s=False)
    r = lbdem("plot", "study.h5", "--out", "plots", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == [
        "study-C.png",
        "study-C_sigma.png",
    ]
    assert "skipped S: no axis point has S" in r.stderr
    for p in (tmp_path / "plots").iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_lbdem_study_plot_of_an_aggregate_file(tmp_path: Path) -> None:
    write_study_aggregate(tmp_path / "sweep.h5", with_s=True)
    r = lbdem("study", "plot", "sweep.h5", "--out", "figs", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "sweep-C.png",
        "sweep-C_sigma.png",
        "sweep-S.png",
    ]
    (tmp_path / "run.h5").write_bytes(b"")  # not a study: refused, exit 2
    assert lbdem("study", "plot", "run.h5", cwd=tmp_path).returncode == 2
