"""Extreme values: every derived quantity is checked before anything runs (finite, positive,
within PetscInt, which is 32 bits in Debian's PETSc, and within MPI's int counts), each failure
one refusal naming the key, the value and what would pass; and the -check report is always
JSON (RFC 8259 has no inf or nan)."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from conftest import channel_case, run_case
from dem_cases import dry_case

REFUSED = 2
INT_MAX = 2**31 - 1


def _no_constant(name: str) -> Any:
    raise AssertionError(f"{name} in the -check report: not JSON")


def machine_memory() -> int:
    """This machine's memory in bytes (MemTotal), what -check weighs estimates against."""
    with open("/proc/meminfo") as f:
        return int(f.readline().split()[1]) * 1024


def refusal(tmp_path, case: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The refusal of a run (exit 2, nothing written) and the -check report of the same case."""
    run = run_case(case, tmp_path / "run", timeout=60)
    assert run.returncode == REFUSED, (run.stdout, run.stderr)
    assert not run.result.exists(), "a refused case must write nothing"
    lines = [s for s in run.stderr.splitlines() if s.startswith("lbdem: error:")]
    check = run_case(case, tmp_path / "check", args=("-check",), timeout=60)
    assert check.returncode == REFUSED, check.stdout
    report = json.loads(check.stdout, parse_constant=_no_constant)
    assert report["ok"] is False and report["errors"]
    return "\n".join(lines), report


def test_width_in_the_wrong_unit_overflows_no_node_count(tmp_path):
    """12000 (metres, meant as 12 um) at dx = 0.4 um: 3e10 nodes across, past PetscInt."""
    case = channel_case()
    case["domain"]["width"] = 12000.0
    message, report = refusal(tmp_path, case)
    assert "domain.width = 12000: 3e+10 lattice spacings of lattice.dx = 4e-07" in message
    assert (
        f"more than the {INT_MAX} that PETSc's PetscInt (32 bits) counts; at most 858.993 m"
        in message
    )
    assert report["lattice"]["ny"] == 0  # never a wrapped, negative count


def test_node_product_beyond_petscint_names_the_dx_that_fits(tmp_path):
    case = channel_case()
    case["domain"].update(length=1.6e-3, width=1.6e-3, depth=0.8e-3)  # 4000 x 4000 x 2000 nodes
    message, _ = refusal(tmp_path, case)
    assert f"domain: 4000 x 4000 x 2000 = 3.2e+10 lattice nodes, more than the {INT_MAX}" in message
    dx = float(message.split("lattice.dx of at least ")[1].split(" m")[0])
    assert dx == pytest.approx(0.4e-6 * (3.2e10 / INT_MAX) ** (1 / 3), rel=1e-3)


def test_tiny_viscosity_gives_no_infinite_force(tmp_path):
    """nu = 1e-300: dt = 1.7e287 s and a force that overflows; refused, and JSON throughout."""
    case = channel_case()
    case["fluid"]["viscosity"] = 1.0e-300
    message, report = refusal(tmp_path, case)
    assert "fluid.pressure_gradient = 100000: the lattice force G dt^2 / (rho dx) (2.4)" in message
    assert "(from fluid.viscosity = 1e-300 m^2/s) is inf, not a finite number" in message
    assert report["lattice"]["force"] is None
    assert report["lattice"]["dt"] == pytest.approx(1.0 / 6.0 * (0.4e-6) ** 2 / 1.0e-300, rel=1e-12)


def test_denormal_viscosity_gives_no_infinite_time_step(tmp_path):
    case = channel_case()
    case["fluid"]["viscosity"] = 5.0e-324
    message, _ = refusal(tmp_path, case)
    assert (
        "fluid.viscosity = 4.94066e-324: gives the time step dt = c_s^2 (tau - 1/2) dx^2 / nu = "
        "inf s" in message
    )


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("run.steps", 2**31),
        ("output.series_interval", 4294967296),
        ("output.snapshot_interval", -(2**31) - 1),
    ],
)
def test_whole_numbers_beyond_petscint(tmp_path, key, value):
    """Read as 32-bit counts they would wrap (4294967296 to 0, 2^31 to -2^31)."""
    case = channel_case()
    section, name = key.split(".")
    case.setdefault(section, {})[name] = value
    message, _ = refusal(tmp_path, case)
    assert (
        f"{key} = {value}: beyond the whole numbers PETSc's PetscInt (32 bits) holds, "
        f"{-INT_MAX - 1} to {INT_MAX}" in message
    )


def test_stop_rule_beyond_the_step_counter(tmp_path):
    case = channel_case(time=1.0)  # dt = 2.67e-8 s: 3.75e7 steps ... at 1000 s, 3.75e10
    case["run"]["time"] = 1000.0
    message, _ = refusal(tmp_path, case)
    steps = math.ceil(1000.0 / (1.0 / 6.0 * (0.4e-6) ** 2 / 1.0e-6))
    assert (
        f"run.time = 1000: needs {steps:.4g} steps of dt = 2.66667e-08 s, more than the {INT_MAX}"
        in message
    )


def test_stop_rule_shorter_than_one_step(tmp_path):
    case = channel_case(time=1.0e-18)  # 3.75e-11 steps: none
    message, _ = refusal(tmp_path, case)
    assert "run.time = 1e-18: shorter than one time step, dt = 2.66667e-08 s" in message


def test_snapshots_beyond_mpi_counts(tmp_path):
    """A snapshot gathers 4 values per node on rank 0 in one MPI_Gatherv (int counts)."""
    case = channel_case()
    case["domain"].update(length=0.4e-6 * 1024, width=0.4e-6 * 1024, depth=0.4e-6 * 600)
    case["output"].update(snapshot_interval=10, profile_bins=16)
    message, _ = refusal(tmp_path, case)
    assert (
        "output.snapshot_interval = 10: a snapshot gathers 4 values of each of the 6.291e+08 nodes"
        in message
    )
    assert "snapshots need at most 536870911 nodes" in message


def test_particle_count_beyond_a_checkpoints_gather(tmp_path):
    """phi 0.3 of 1 um spheres in a 1 mm cube: 7e7 particles."""
    case = dry_case(
        1.0e-3, 1.0e-3, 1.0e-3, psd={"type": "monodisperse", "radius": 1.0e-6}, volume_fraction=0.3
    )
    message, _ = refusal(tmp_path, case)
    most = (2**31 - 1) // (
        33 + 4 * 16
    )  # RECORD_FIXED reals (record.h) and 16 contacts of 4 per particle
    assert (
        "particles.volume_fraction = 0.3: fills the 0.001 x 0.001 x 0.001 m box with 7.162e+07 "
        "particles" in message
    )
    assert f"more than the {most} a checkpoint gathers within MPI's int counts" in message


def test_dry_scene_memory_against_the_machine(tmp_path):
    """A dry scene's particles are weighed against the machine's memory too (3480 B each: 17
    vectors of 3 doubles and the history of 96 contacts)."""
    total = machine_memory()
    n = 1.2 * 0.9 * total / 3480  # particles beyond 90 % of memory, but within the gather limit
    if n > (2**31 - 1) // 92:
        pytest.skip("this machine's memory holds more particles than a checkpoint gathers")
    a = 1.0e-6
    side = (n * 4 / 3 * math.pi * a**3 / 0.3) ** (1 / 3)
    side = math.ceil(side / 0.4e-6) * 0.4e-6
    case = dry_case(
        side, side, side, psd={"type": "monodisperse", "radius": a}, volume_fraction=0.3
    )
    message, _ = refusal(tmp_path, case)
    assert message.count("lbdem: error:") == 1 and "domain: the " in message
    assert "particles and the decomposition of" in message and "GB of this machine" in message


def test_stiffness_beyond_a_double_refuses_the_dem_step(tmp_path):
    """E = 1e308 Pa on 1e-300 kg/m^3 spheres: the (2.7) limit is 0 s, no finite substep count."""
    case = dry_case(
        8e-6, 8e-6, 8e-6, psd={"type": "monodisperse", "radius": 1.0e-6}, volume_fraction=0.1
    )
    case["particles"]["density"] = 1.0e-300
    case["particles"]["contact"]["young_modulus"] = 1.0e308
    message, _ = refusal(tmp_path, case)
    assert (
        "particles.contact.young_modulus = 1e+308: with particles.density = 1e-300 the step limit "
        "(2.7)" in message
    )
    assert "not a finite positive number" in message


def test_substeps_beyond_petscint(tmp_path):
    """A suspension whose DEM needs more substeps per fluid step than a PetscInt holds."""
    case = channel_case(walls="none", gradient=0.0)
    case["particles"] = {
        "density": 1000.0,
        "positions": [0.8e-6, 3.2e-6, 0.8e-6, 1.0e-6],
        "contact": {"young_modulus": 1.0e300},
    }
    case["domain"].update(length=4.0e-6, depth=4.0e-6)
    case["dem"] = {"substeps": "auto"}
    message, _ = refusal(tmp_path, case)
    assert "dem.substeps: dt_DEM / dt_max = " in message
    assert (
        f"DEM substeps per step for stability.max_dem_dt_ratio = 0.5, more than the {INT_MAX}"
        in message
    )


def test_dry_scene_weighs_the_decomposition_it_shares(tmp_path):
    """Two particles in a channel 1 m long: the DMDA of 2.5e6 x 20 x 20 nodes whose
    decomposition they share holds 22 B per node (measured: 15.5 GB before the run's first
    step), so the estimate counts it and the case is refused on this machine."""
    total = machine_memory()
    if 24 * 1e9 < 0.9 * total:
        pytest.skip("this machine holds a DMDA of 1e9 nodes")
    case = dry_case(
        1.0, 8e-6, 8e-6, walls="smooth", positions=[2e-6, 4e-6, 4e-6, 1e-6, 5e-6, 4e-6, 4e-6, 1e-6]
    )
    message, report = refusal(tmp_path, case)
    assert "domain: the 2 particles and the decomposition of 2500000 x 20 x 20 nodes" in message
    assert report["memory_bytes"] >= 22 * 1e9


def test_wall_sphere_radius_beyond_petscint(tmp_path):
    """A rough wall's lattice rows behind the wall spheres, 2 a_w / dx, must be countable too."""
    case = channel_case(walls="rough")
    case["particles"] = {
        "density": 1000.0,
        "positions": [0.8e-6, 3.2e-6, 0.8e-6, 1.0e-6],
        "contact": {"young_modulus": 1.0e7},
    }
    case["walls"]["sphere_radius"] = 1000.0
    message, _ = refusal(tmp_path, case)
    assert (
        "walls.sphere_radius = 1000: 5e+09 lattice spacings, more than PETSc's PetscInt counts"
        in message
    )
