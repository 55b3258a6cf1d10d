"""Suspension scenes (fluid and particles, PSM coupling) for the coupling tests: case builders in
SI units and the published references they are checked against."""

from __future__ import annotations

import math
from typing import Any

DX = 0.4e-6
RHO = 1000.0
NU = 1.0e-6
CONTACT = {"young_modulus": 1.0e7, "poisson_ratio": 0.3, "restitution": 0.8, "friction": 0.5}


def suspension_case(
    nx: int,
    ny: int,
    nz: int,
    positions: list[float],
    walls: str = "none",
    gradient: float = 0.0,
    steps: int = 200,
    velocities: list[float] | None = None,
    series: int = 10,
    **particles: Any,
) -> dict[str, Any]:
    """nx x ny x nz nodes of water-like fluid with explicit particles (x, y, z, radius per
    particle, m). The contact radius unless particles names another: the coupling tests measure
    the paper's PSM (the default radius, fitted, is tests/solver/test_psm_radius.py's)."""
    block: dict[str, Any] = {
        "density": RHO,
        "positions": positions,
        "contact": dict(CONTACT),
        "hydrodynamic_radius": "contact",
        **particles,
    }
    if velocities:
        block["velocities"] = velocities
    return {
        "name": "suspension",
        "domain": {"length": nx * DX, "width": ny * DX, "depth": nz * DX},
        "lattice": {"dx": DX, "tau": 1.0},
        "fluid": {"density": RHO, "viscosity": NU, "pressure_gradient": gradient},
        "walls": {"type": walls},
        "particles": block,
        "run": {"steps": steps},
        "output": {
            "series_interval": series,
            "profile_interval": steps,
            "profile_bins": min(ny, 8),
        },
    }


def sangani_acrivos_sc(phi: float) -> float:
    """Drag K = F / (6 pi mu a U) of a simple cubic array of spheres at volume fraction phi, U the
    superficial velocity: Hasimoto's series as extended by Sangani & Acrivos (1982), which matches
    Zick & Homsy (1982) to 0.1% up to phi = 0.2 (4.292 at phi = 0.125)."""
    c = phi ** (1.0 / 3.0)
    return 1.0 / (1.0 - 1.7601 * c + phi - 1.5593 * phi**2 + 3.9799 * c**8 - 3.0734 * c**10)


def sphere_volume(a: float) -> float:
    return 4.0 / 3.0 * math.pi * a**3


A_SMALL, A_LARGE = 1.0e-6, 1.6e-6  # dense_suspension's radii


def dense_suspension(steps: int = 200, **output: Any) -> dict[str, Any]:
    """Bidisperse at phi 0.3 between rough walls, driven down the channel: 32 x 35 x 20 nodes (the
    lattice reaches a_w into each wall), two chunks along x, so that x splits in two with more than
    the halo beyond each half, and 12 ranks cut y and z thinner than the halo."""
    return {
        "name": "grid-suspension",
        "domain": {"length": 12.8e-6, "width": 12.0e-6, "depth": 8.0e-6},
        "lattice": {"dx": DX, "tau": 1.0},
        "fluid": {"density": 1000.0, "viscosity": 1.0e-6, "pressure_gradient": 2.0e7},
        "walls": {"type": "rough"},
        "particles": {
            "density": 1000.0,
            "volume_fraction": 0.3,
            "psd": {
                "type": "bidisperse",
                "small_radius": A_SMALL,
                "large_radius": A_LARGE,
                "small_number_fraction": 0.6,
            },
            "contact": {
                "young_modulus": 1.0e7,
                "poisson_ratio": 0.3,
                "restitution": 0.8,
                "friction": 0.5,
            },
            "hydrodynamic_torque": True,
            "seed": 5,
        },
        "dem": {"substeps": "auto", "check_exchange": True},
        "run": {"steps": steps},
        "output": {
            "series_interval": 10,
            "profile_interval": 100,
            "profile_bins": 10,
            "snapshot_interval": 100,
            **output,
        },
    }
