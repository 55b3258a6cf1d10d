"""Every refusal of a case: exit code 2, one line naming the key, the value and the limit, and
nothing run or written."""

from __future__ import annotations

import json

import pytest

from conftest import channel_case, read_result, run_case

REFUSED = 2


def refused(tmp_path, case, *args, ranks=1):
    run = run_case(case, tmp_path, ranks=ranks, args=args)
    assert run.returncode == REFUSED, (run.stdout, run.stderr)
    assert not run.result.exists(), "a refused case must write nothing"
    lines = [line for line in run.stderr.splitlines() if line.startswith("lbdem: error:")]
    assert lines, run.stderr
    return "\n".join(lines)


def check_report(tmp_path, case):
    run = run_case(case, tmp_path, args=("-check",))
    assert run.returncode == 0, (run.stdout, run.stderr)
    return json.loads(run.stdout)


def test_unknown_key(tmp_path):
    case = channel_case()
    case["domain"]["lenght"] = 1e-6
    assert "domain_lenght = 1.0e-06: unknown key" in refused(tmp_path, case)


def test_key_the_scene_does_not_use(tmp_path):
    case = channel_case()
    case["walls"]["sphere_radius"] = 1e-6  # only rough walls have spheres
    assert (
        "walls_sphere_radius = 1.0e-06: unknown key, or a key this scene does not use"
        in refused(tmp_path, case)
    )


def test_dem_block_without_particles(tmp_path):
    case = channel_case()
    case["dem"] = {"dt": 1e-9}
    assert "dem: this scene has no particles" in refused(tmp_path, case)


def test_wrong_type(tmp_path):
    case = channel_case()
    case["fluid"]["viscosity"] = "water"
    assert "fluid.viscosity = water: not a number" in refused(tmp_path, case)
    case = channel_case(steps=1.5)
    assert "run.steps = 1.5: not a whole number" in refused(tmp_path, case)


def test_walls_type_must_be_known(tmp_path):
    case = channel_case(walls="slippery")
    assert "walls.type = slippery: not one of smooth | none | rough" in refused(tmp_path, case)


@pytest.mark.parametrize(
    ("section", "key"),
    [
        ("domain", "width"),
        ("domain", "length"),
        ("lattice", "dx"),
        ("fluid", "density"),
        ("fluid", "viscosity"),
    ],
)
def test_non_positive_sizes(tmp_path, section, key):
    case = channel_case()
    case[section][key] = -1.0
    assert f"{section}.{key} = -1: must be positive" in refused(tmp_path, case)


def test_missing_required_key(tmp_path):
    case = channel_case()
    del case["fluid"]["viscosity"]
    assert "fluid.viscosity: missing" in refused(tmp_path, case)


def test_length_not_a_whole_multiple_of_dx(tmp_path):
    case = channel_case()
    case["domain"]["depth"] = 1.5e-6  # 3.75 spacings of 0.4 um
    assert (
        "domain.depth = 1.5e-06: not a whole multiple of lattice.dx = 4e-07 (3.75 spacings)"
        in refused(tmp_path, case)
    )


def test_tau_at_one_half(tmp_path):
    case = channel_case(tau=0.5)
    assert "lattice.tau = 0.5: must exceed 0.5" in refused(tmp_path, case)


def test_expected_mach_above_limit(tmp_path):
    """Clear-fluid centreline G W^2 / (8 rho nu) = 1e10 * 6.4e-6^2 / 8e-3 = 51.2 m/s;
    in lattice units 51.2 * dt / dx / c_s = 5.912."""
    case = channel_case(gradient=1.0e10)
    message = refused(tmp_path, case)
    assert (
        "fluid.pressure_gradient = 1e+10: expected Mach number 5.912 exceeds stability.max_mach = "
        "0.3" in message
    )


def test_rank_count_the_lattice_cannot_split(tmp_path):
    case = channel_case(ny=2, nx=4, nz=1)
    message = refused(tmp_path, case, ranks=3)
    assert (
        "ranks = 3" in message
        and "largest workable rank count below it is 2 (at most 2 in all)" in message
    )


def test_no_stop_rule(tmp_path):
    case = channel_case()
    case["run"] = {"max_wall_time": 10}
    assert "run: no stop rule" in refused(tmp_path, case)


def test_length_rule_without_flow(tmp_path):
    case = channel_case(gradient=0.0, length_over_width=10)
    assert "run.length_over_width = 10: the fluid does not move" in refused(tmp_path, case)


def test_profile_bins_beyond_nodes(tmp_path):
    case = channel_case(ny=8)
    case["output"]["profile_bins"] = 9
    assert (
        "output.profile_bins = 9: must be between 1 and the 8 nodes across the channel"
        in refused(tmp_path, case)
    )


def suspension_case(radius: float = 1.0e-6, **extra):
    """A channel with one particle: the smallest suspension."""
    case = channel_case(nx=16, nz=16)
    case["particles"] = {
        "density": 1000.0,
        "positions": [0.8e-6, 3.2e-6, 0.8e-6, radius],
        "contact": {
            "young_modulus": 1.0e7,
            "poisson_ratio": 0.3,
            "restitution": 0.8,
            "friction": 0.5,
        },
        **extra,
    }
    return case


def test_suspension_refuses_dem_dt(tmp_path):
    case = suspension_case()
    case["dem"] = {"dt": 1.0e-9}
    assert "dem.dt = 1.0e-09: with fluid the step follows from (2.4)" in refused(tmp_path, case)


def test_suspension_refuses_particles_below_two_lattice_spacings(tmp_path):
    # a = 0.7 um at dx = 0.4 um: a/dx = 1.75 < 2; the message names dx, a/dx and the dx that would
    # pass
    # (with the contact radius: the default, fitted, is refused first, below 2.5;
    # test_psm_radius.py)
    msg = refused(tmp_path, suspension_case(radius=0.7e-6, hydrodynamic_radius="contact"))
    assert (
        "lattice.dx = 4e-07: a_min / dx = 1.75 resolves the smallest particles (radius 7e-07 m) "
        "with fewer than 2 lattice spacings per radius; lattice.dx at most 3.5e-07 m" in msg
    )


def test_suspension_warns_below_two_and_a_half_lattice_spacings(tmp_path):
    # with the contact radius: the default, fitted, is refused below 2.5 (test_psm_radius.py)
    report = check_report(tmp_path, suspension_case(radius=0.9e-6, hydrodynamic_radius="contact"))
    assert report["ok"] is True
    assert report["resolution"] == pytest.approx(2.25, rel=1e-12)
    assert any("a_min / dx = 2.25 is below 2.5" in w for w in report["warnings"])


def test_a_lone_particle_must_clear_its_own_image(tmp_path):
    # one particle of 1.2 um in a periodic box of 16 nodes (6.4 um) across z: 2 a + 2 dx = 3.2 um
    # passes,
    # 7 nodes (2.8 um) do not
    case = suspension_case(radius=1.2e-6)
    case["walls"] = {"type": "none"}
    case["domain"]["depth"] = 7 * 0.4e-6
    case["particles"]["positions"] = [0.8e-6, 3.2e-6, 1.2e-6, 1.2e-6]
    msg = refused(tmp_path, case)
    assert (
        "domain.depth = 2.8e-06: a periodic length must keep the particle clear of its own image, "
        "2 a + 2 dx = 3.2e-06 m" in msg
    )


def test_hydrodynamic_radius_is_contact_calibrated_fitted_or_a_number(tmp_path):
    msg = refused(tmp_path, suspension_case(hydrodynamic_radius="bigger"))
    assert (
        "particles.hydrodynamic_radius = bigger: not one of contact | calibrated | fitted, or a "
        "number k (a + k dx^2 / a)" in msg
    )


def test_calibrated_hydrodynamic_radius_only_at_tau_one(tmp_path):
    """The calibration's constant is fitted at tau = 1; the PSM's drag error depends on tau
    (solver/PSM.md), so at another tau it would correct by the wrong amount."""
    case = suspension_case(hydrodynamic_radius="calibrated")
    case["lattice"]["tau"] = 0.8
    msg = refused(tmp_path, case)
    assert (
        "particles.hydrodynamic_radius = calibrated: its constant is fitted at lattice.tau = 1, "
        "and lattice.tau = 0.8" in msg
    )
    assert "hydrodynamic_radius: contact" in msg


def test_rough_walls_of_any_radius_move_the_lattice_edge_behind_the_sphere_centres(tmp_path):
    """W + 2 a_w = 6.4 + 2.2 um = 21.5 dx: the lattice's edges move out to the next half spacing
    behind the wall spheres' centre planes, ceil(2 a_w / dx) / 2 = 3 dx below y = 0 (the
    centres 0.25 dx inside it), and the suspension runs on 1 and 2 ranks alike, conserving
    momentum (the paper's rough walls have a_w = a_min of any size)."""
    case = suspension_case(radius=1.1e-6)
    case["walls"] = {"type": "rough"}
    case["run"] = {"steps": 40}
    case["output"]["series_interval"] = 10
    report = check_report(tmp_path / "check", case)
    assert report["ok"] and (report["ny_lattice"], report["lattice_offset"]) == (22, 3.0)
    one = run_case(case, tmp_path / "one")
    two = run_case(case, tmp_path / "two", ranks=2)
    assert one.returncode == 0 and two.returncode == 0, (one.stderr, two.stderr)
    a, b = read_result(one.result), read_result(two.result)
    for name in ("mean_velocity", "momentum_error", "hydrodynamic_force_x"):
        assert (a.series[name] == b.series[name]).all(), name
    assert abs(a.series["momentum_error"]).max() < 1e-12


def test_output_file_that_cannot_be_created(tmp_path):
    run = run_case(
        channel_case(), tmp_path, args=("-output", str(tmp_path / "no" / "such" / "dir.h5"))
    )
    assert run.returncode == REFUSED
    assert "output.file = " in run.stderr and "cannot be created" in run.stderr


def test_bad_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("domain: [1, 2\n  lattice: {")
    run = run_case(bad, tmp_path)
    assert run.returncode == REFUSED and "not valid YAML" in run.stderr
    run = run_case(tmp_path / "absent.yaml", tmp_path)
    assert run.returncode == REFUSED and "absent.yaml: cannot be read" in run.stderr


def test_command_line_overrides_the_file(tmp_path):
    """-KEY VALUE wins over the YAML: here it makes a valid case invalid."""
    message = refused(tmp_path, channel_case(), "-lattice_tau", "0.4")
    assert "lattice.tau = 0.4: must exceed 0.5" in message


def test_refusal_keeps_an_existing_result(tmp_path):
    """A refused case loses nothing already written: the old result file stays as it was."""
    good = run_case(channel_case(steps=10), tmp_path)
    assert good.returncode == 0
    before = good.result.read_bytes()
    bad = run_case(channel_case(tau=0.3), tmp_path)
    assert bad.returncode == REFUSED
    assert good.result.read_bytes() == before


def test_check_lists_every_error_as_json(tmp_path):
    case = channel_case(tau=0.5)
    case["fluid"]["density"] = 0
    run = run_case(case, tmp_path, args=("-check",))
    assert run.returncode == REFUSED
    report = json.loads(run.stdout)
    assert report["ok"] is False
    assert any("lattice.tau = 0.5" in e for e in report["errors"])
    assert any("fluid.density = 0" in e for e in report["errors"])
    assert not run.result.exists()


def test_check_reports_the_paper_lattice(tmp_path):
    """Paper check (DESIGN.md 4): dx = 0.4 um, tau = 1, nu = 1e-6 give dt = 2.667e-8 s; the
    force density G / rho dt^2 / dx; the paper's 160 x 250 x 95 lattice."""
    case = channel_case(gradient=2.0e6, steps=1000)
    case["domain"] = {"length": 64e-6, "width": 100e-6, "depth": 38e-6}
    run = run_case(case, tmp_path, args=("-check",))
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert report["ok"] is True and report["errors"] == []
    lat = report["lattice"]
    assert (lat["nx"], lat["ny"], lat["nz"]) == (160, 250, 95)
    assert lat["dt"] == pytest.approx(2.6667e-8, rel=1e-4)
    assert lat["viscosity"] == pytest.approx(1 / 6, rel=1e-15)
    assert lat["force"] == pytest.approx(2.0e6 / 1000 * lat["dt"] ** 2 / 0.4e-6, rel=1e-12)
    # expected Mach: G W^2 / (8 rho nu) in lattice units over c_s
    u = 2.0e6 * 100e-6**2 / (8 * 1000 * 1e-6) * lat["dt"] / 0.4e-6
    assert report["mach"] == pytest.approx(u * 3**0.5, rel=1e-12)
    assert report["steps"] == 1000
    assert report["modules"] == ["fluid", "forcing", "smooth_walls"]
    nodes = 160 * 250 * 95  # one array of 27 doubles a node (updated in place), not two
    assert 216 * nodes <= report["memory_bytes"] < 432 * nodes
    assert not run.result.exists()


def test_check_steps_from_the_time_rule(tmp_path):
    case = channel_case(time=1.0e-6)  # dt = 2.667e-8 s at dx = 0.4 um
    report = json.loads(run_case(case, tmp_path, args=("-check",)).stdout)
    assert report["steps"] == 38  # ceil(1e-6 / 2.6667e-8 = 37.5)


def test_suspension_mach_uses_the_krieger_dougherty_viscosity(tmp_path):
    """The paper's densest case (section 3.2: P2 at phi = 0.55, G = 16 MPa/m, W = 100 um) runs at
    C/c_s <= 0.233: the clear-fluid centreline G W^2 / (8 rho nu) would be Mach 2.3. The
    estimate divides it by eta_s/eta_f = (1 - phi/phi_rcp)^(-2.5 phi_rcp), the correlation of
    the paper's figure 20, with phi_rcp from (2.13); the length rule's steps likewise."""
    case = channel_case(gradient=1.6e7, walls="rough", length_over_width=1800)
    case["domain"] = {"length": 64e-6, "width": 100e-6, "depth": 38e-6}
    case["output"]["profile_bins"] = 25
    p2 = {
        "type": "weibull",
        "shape": 1.0,
        "scale": 1.3e-6,
        "min_radius": 1.0e-6,
        "max_radius": 3.9e-6,
        "radius_step": 0.1e-6,
    }
    case["particles"] = {
        "volume_fraction": 0.55,
        "density": 1000.0,
        "psd": p2,
        "contact": {"young_modulus": 1.0e7},
    }
    case["dem"] = {"substeps": "auto"}
    report = check_report(tmp_path, case)
    assert report["ok"] is True, report["errors"]
    phi, rcp, dt = (
        report["species"]["volume_fraction"],
        report["species"]["phi_rcp"],
        report["lattice"]["dt"],
    )
    eta = (1 - phi / rcp) ** (-2.5 * rcp)
    u = 1.6e7 * 100e-6**2 / (8 * 1000 * 1e-6 * eta) * dt / 0.4e-6
    assert report["mach"] == pytest.approx(u * 3**0.5, rel=1e-9)
    assert 0.1 < report["mach"] < 0.233
    mean = 1.6e7 * 100e-6**2 / (12 * 1000 * 1e-6 * eta)  # mean velocity, m/s
    assert report["steps"] == pytest.approx(1800 * 100e-6 / mean / dt, abs=1)
