"""Synthetic result files in the layout of solver/RESULT.md, and a dry DEM scene for the solver."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import yaml

DX = 0.4e-6
REPO = Path(__file__).resolve().parents[2]
SOLVER = REPO / "solver" / "build" / "lbdem"
needs_solver = pytest.mark.skipif(not SOLVER.exists(), reason="solver/build/lbdem is missing")


def solve(case: dict[str, Any], folder: Path, wait: bool = True) -> tuple[Path, Any]:
    """Run the solver on one rank (no mpirun) in folder; the result file and the process."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "case.yaml").write_text(yaml.safe_dump(case, sort_keys=False))
    result = folder / "result.h5"
    cmd = [str(SOLVER), "case.yaml", "-output", str(result)]
    with open(folder / "solver.log", "wb") as out:  # the child keeps its own descriptor
        proc = subprocess.Popen(cmd, cwd=folder, stdout=out, stderr=subprocess.STDOUT)
    if wait:
        assert proc.wait(timeout=60) == 0, (folder / "solver.log").read_text()
    return result, proc


def c_and_c_sigma(cj: np.ndarray, bulk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C (3.2) and C_sigma (3.3) of rows x K C_j, written out from the paper."""
    c = cj @ bulk / bulk.sum()
    k = cj.shape[1]
    cs = 4 / k * np.abs(cj[:, :, None] - cj[:, None, :]).sum(axis=(1, 2)) / k
    return c, cs


def _extendible(group: h5py.Group, name: str, data: np.ndarray, unit: str) -> None:
    data = np.asarray(data)
    ds = group.create_dataset(
        name, data=data, maxshape=(None, *data.shape[1:]), chunks=(16, *data.shape[1:])
    )
    ds.attrs["unit"] = unit


def write_particle_result(
    path: Path,
    *,
    radius: np.ndarray,
    count: np.ndarray,
    cj: np.ndarray,
    phi_j: np.ndarray,
    width: float,
    steps: np.ndarray,
    l_over_w: np.ndarray | None = None,
    profile_rows: list[int] | None = None,
    velocity: np.ndarray | None = None,
    status: str = "completed",
) -> dict[str, Any]:
    """A particle scene (a suspension with ``l_over_w`` and ``velocity``, else a dry one):
    series rows at ``steps``, profiles at the series rows ``profile_rows`` (default: all)."""
    radius, count = np.asarray(radius, float), np.asarray(count)
    length = depth = 16 * DX
    bulk = count * 4 / 3 * np.pi * radius**3 / (length * width * depth)
    c, cs = c_and_c_sigma(cj, bulk)
    rows = list(range(len(steps))) if profile_rows is None else profile_rows
    bins = phi_j.shape[-1]
    y = (np.arange(bins) + 0.5) * width / bins
    case = {
        "name": "synthetic",
        "domain": {"length": length, "width": width, "depth": depth},
        "lattice": {"dx": DX, "tau": 1.0},
        "walls": {"type": "smooth"},
        "particles": {"density": 1000.0},
        "dem": {"dt": 1e-9},
        "run": {"steps": int(steps[-1])},
        "output": {"series_interval": 1, "profile_bins": bins},
    }
    if l_over_w is not None:
        case["fluid"] = {"density": 1000.0, "viscosity": 1e-6, "pressure_gradient": 2e6}
    with h5py.File(path, "w", libver="latest") as f:
        f.attrs.update(
            {
                "format": "lbdem-result/1",
                "solver_version": "0.1.0",
                "case": yaml.safe_dump(case, sort_keys=False).replace("1.0e-09", "1e-9"),
                "status": status,
                "message": f"{status} {int(steps[-1])} steps",
                "ranks": 1,
            }
        )
        lattice = f.create_group("lattice")
        lattice.attrs.update(
            {"nx": 16, "ny": round(width / DX), "nz": 16, "dx": DX, "dt": 1e-9, "tau": 1.0}
        )
        s = f.create_group("series")
        _extendible(s, "step", np.asarray(steps, np.int64), "1")
        _extendible(s, "time", np.asarray(steps) * 1e-9, "s")
        if l_over_w is not None:
            _extendible(s, "L_over_W", l_over_w, "1")
            _extendible(s, "mean_velocity", np.full(len(steps), 0.02), "m/s")
        _extendible(s, "C_j", cj, "1")
        _extendible(s, "C", c, "1")
        if len(radius) > 1:
            _extendible(s, "C_sigma", cs, "1")
        _extendible(s, "wall_time", np.linspace(0, 1, len(steps)), "s")
        p = f.create_group("profiles")
        p.create_dataset("y", data=y).attrs["unit"] = "m"
        _extendible(p, "step", np.asarray(steps, np.int64)[rows], "1")
        _extendible(p, "phi", phi_j.sum(axis=1), "1")
        _extendible(p, "phi_j", phi_j, "1")
        if velocity is not None:
            _extendible(p, "velocity", velocity, "m/s")
        sp = f.create_group("species")
        for name, data, unit in (
            ("radius", radius, "m"),
            ("count", count, "1"),
            ("number_fraction", count / count.sum(), "1"),
            ("bulk_volume_fraction", bulk, "1"),
        ):
            sp.create_dataset(name, data=data).attrs["unit"] = unit
        m1 = float(np.dot(radius, count) / count.sum())
        sp.attrs.update(
            {
                "M1": m1,
                "M2": float(np.dot((radius - m1) ** 2, count) / count.sum()),
                "M3": 0.5,
                "phi_rcp": 0.66,
                "volume_fraction": float(bulk.sum()),
                "unit": "M1: m, M2: m^2, M3 and phi_rcp: 1",
            }
        )
    return {"case": case, "C": c, "C_sigma": cs, "bulk": bulk, "y": y}


def write_fluid_result(path: Path, *, width: float, steps: np.ndarray, bins: int = 8) -> None:
    """A fluid scene: L/W, mean velocity and a parabolic velocity profile, no particles."""
    y = (np.arange(bins) + 0.5) * width / bins
    mean = 0.01 * (1 + np.arange(len(steps)))
    profile = 6 * mean[:, None] * (y / width) * (1 - y / width)
    case = {"name": "fluid", "domain": {"length": 8 * DX, "width": width, "depth": 4 * DX}}
    with h5py.File(path, "w", libver="latest") as f:
        f.attrs.update({"format": "lbdem-result/1", "case": yaml.safe_dump(case)})
        f.attrs.update({"status": "completed", "message": "done"})
        f.create_group("lattice").attrs.update({"nx": 8, "ny": bins, "nz": 4, "dx": DX})
        s = f.create_group("series")
        _extendible(s, "step", np.asarray(steps, np.int64), "1")
        _extendible(s, "L_over_W", np.cumsum(mean), "1")
        _extendible(s, "mean_velocity", mean, "m/s")
        p = f.create_group("profiles")
        p.create_dataset("y", data=y).attrs["unit"] = "m"
        _extendible(p, "step", np.asarray(steps, np.int64), "1")
        _extendible(p, "velocity", profile, "m/s")


# A dry DEM scene with explicit positions: three species, seven layers of nine spheres.
X, W, Z = 24 * DX, 100 * DX, 24 * DX  # 9.6 um x 40 um x 9.6 um
LAYERS = [
    (3e-6, 1.0e-6),
    (9e-6, 1.6e-6),
    (15e-6, 1.0e-6),
    (21e-6, 1.6e-6),
    (27e-6, 1.6e-6),
    (33e-6, 1.2e-6),
    (37e-6, 1.0e-6),
]


def dry_scene(steps: int, speed: float = 0.0, seed: int = 1, **output: Any) -> dict[str, Any]:
    """The scene as a case: spheres at rest, or moving at up to ``speed`` (m/s) in random
    directions, between smooth walls; a series row every step unless ``output`` says."""
    rng = np.random.default_rng(seed)
    positions: list[float] = []
    for y, a in LAYERS:
        for k in range(9):
            positions += [(k % 3 + 0.5) * X / 3, y, (k // 3 + 0.5) * X / 3, a]
    n = len(positions) // 4
    particles: dict[str, Any] = {
        "density": 1000.0,
        "positions": positions,
        "contact": {
            "young_modulus": 1.0e7,
            "poisson_ratio": 0.3,
            "restitution": 0.8,
            "friction": 0.5,
        },
    }
    if speed:
        particles["velocities"] = [float(v) for v in rng.uniform(-speed, speed, 3 * n)]
    return {
        "name": "dry",
        "domain": {"length": X, "width": W, "depth": Z},
        "lattice": {"dx": DX},
        "walls": {"type": "smooth"},
        "particles": particles,
        "dem": {"dt": 1.0e-10},
        "run": {"steps": steps},
        "output": {"series_interval": 1, **output},
    }
