"""Dry DEM scenes for the particle tests: case builders, -check, and Hertz theory references."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from conftest import MPI_ENV, SOLVER, write_case

DX = 0.4e-6
RHO = 1000.0
E_YOUNG = 1.0e7
NU = 0.3


def dry_case(
    length: float, width: float, depth: float, walls: str = "none", **particles: Any
) -> dict[str, Any]:
    """A dry scene (particles, no fluid) in SI units; particles keys go into the particles block."""
    contact = particles.pop("contact", {})
    case: dict[str, Any] = {
        "name": "dry",
        "domain": {"length": length, "width": width, "depth": depth},
        "lattice": {"dx": DX},
        "walls": {"type": walls},
        "particles": {
            "density": RHO,
            **particles,
            "contact": {
                "young_modulus": E_YOUNG,
                "poisson_ratio": NU,
                "restitution": 0.8,
                "friction": 0.5,
                **contact,
            },
        },
        "dem": {"dt": 1.0e-10},
        "run": {"steps": 100},
        "output": {"series_interval": 1},
    }
    return case


def falling_case(steps: int, output: dict[str, Any]) -> dict[str, Any]:
    """A frictional bidisperse packing falling sideways between smooth walls: particles cross
    the subdomain boundaries in y and z and the periodic one in z (test_dem_parallel,
    test_dem_checkpoint)."""
    case = dry_case(
        8e-6,
        12e-6,
        12e-6,
        walls="smooth",
        volume_fraction=0.35,
        seed=3,
        psd={
            "type": "bidisperse",
            "small_radius": 0.8e-6,
            "large_radius": 1.2e-6,
            "small_number_fraction": 0.6,
        },
        contact={"restitution": 0.8, "friction": 0.5},
    )
    case["particles"]["gravity"] = [3000.0, -5000.0, 4000.0]
    case["dem"]["dt"] = 1e-8
    case["run"]["steps"] = steps
    case["output"] = output
    return case


def check(
    case: dict[str, Any], workdir: Path, ranks: int = 1, args: tuple[str, ...] = ()
) -> tuple[int, dict[str, Any], str]:
    """lbdem CASE -check [ARGS]: exit code, the JSON report and stderr."""
    workdir.mkdir(parents=True, exist_ok=True)
    path = write_case(case, workdir / "check.yaml")
    # one rank runs as an MPI singleton: mpirun spends two seconds on a non-zero exit
    cmd = (
        [str(SOLVER), str(path), "-check", *args]
        if ranks == 1
        else ["mpirun", "-n", str(ranks), str(SOLVER), str(path), "-check", *args]
    )
    proc = subprocess.run(
        cmd, env={**os.environ, **MPI_ENV}, capture_output=True, text=True, timeout=120, check=False
    )
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    return proc.returncode, json.loads(lines[0]) if lines else {}, proc.stderr


def series(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        return {k: f["series"][k][...] for k in f["series"]}


def snapshots(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        g = f["snapshots/particles"]
        out = {k: g[k][...] for k in g}
        out["step"] = f["snapshots/step"][...]
        return out


def estar(young: float = E_YOUNG, nu: float = NU) -> float:
    """Effective modulus of two like spheres (DESIGN.md 4)."""
    return young / (2.0 * (1.0 - nu * nu))


def mass(a: float) -> float:
    return RHO * 4.0 / 3.0 * math.pi * a**3


def hertz_peak_overlap(mstar: float, rstar: float, v: float) -> float:
    """Largest overlap of an elastic Hertz impact at approach speed v:
    (15 m* v^2 / (16 E* sqrt R*))^(2/5)."""
    return (15.0 * mstar * v * v / (16.0 * estar() * math.sqrt(rstar))) ** 0.4


def hertz_duration(mstar: float, rstar: float, v: float) -> float:
    """Duration of an elastic Hertz impact: 2 (d_max / v) int_0^1 (1 - x^(5/2))^(-1/2) dx."""
    integral = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)  # B(2/5, 1/2) / (5/2)
    return 2.0 * hertz_peak_overlap(mstar, rstar, v) / v * integral
