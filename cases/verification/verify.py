"""`make verify`: error against run time (issue 9), one ladder of resolutions (or DEM time steps)
for each verification case, each rung's error against its analytic or published reference and
the solver's own wall time (/timing total, the step loop), the fitted order of convergence, one
log-log plot of error against run time, and the resolution a given accuracy needs.

    .venv/bin/python cases/verification/verify.py                  # full ladder: out/verify/full
    .venv/bin/python cases/verification/verify.py --ladder reduced # tests/solver/test_verify.py

Every run is one rank, one after the other (--jobs N: N at once). The cases (DESIGN.md 4, the
paper's section 2.2):
  poiseuille    plane Poiseuille flow between smooth walls against G y (W - y) / (2 rho nu)
  shear_wave    a decaying shear wave against the viscous rate nu k^2
  collision     an elastic Hertz impact of two spheres, in DEM dt, against Hertz's contact time
  drag_array    a fixed sphere in a periodic simple cubic array against Sangani & Acrivos (1982)
  suspension    a neutrally buoyant suspension in a periodic box under G against <u> = G t / rho
  settling      a sphere settling between two walls at a quarter of the gap against Faxen (1923)
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
ENV = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}

DX = 0.4e-6  # m
RHO = 1000.0  # kg/m^3
NU = 1.0e-6  # m^2/s
MU = RHO * NU
DT_FLUID = DX * DX / (6.0 * NU)  # (2.4) at tau = 1
CONTACT = {"young_modulus": 1.0e7, "poisson_ratio": 0.3, "restitution": 0.8, "friction": 0.5}
TARGETS = (0.1, 0.01, 0.001)  # the accuracies of the needed-resolution table
JOBS = 1  # solver runs at once (run_ladder's jobs); 1 keeps each run's wall time its own


# Running the solver


@dataclass
class Output:
    series: dict[str, np.ndarray]
    profiles: dict[str, np.ndarray]
    lattice: dict[str, float]
    wall_time: float  # s, the solver's /timing total


def solve(case: dict[str, Any], folder: Path) -> Output:
    """Run lbdem on one rank on a case and read back its result file."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "case.yaml"
    path.write_text(yaml.safe_dump(case, sort_keys=False))
    result = folder / "result.h5"
    proc = subprocess.run(
        [str(SOLVER), str(path), "-output", str(result)],
        cwd=folder, env=ENV, capture_output=True, text=True, timeout=1200, check=False,
    )  # fmt: skip
    if proc.returncode != 0:
        raise RuntimeError(f"{folder.name}: lbdem exited {proc.returncode}: {proc.stderr[-2000:]}")
    with h5py.File(result, "r") as f:
        return Output(
            series={k: f["series"][k][...] for k in f["series"]},
            profiles={k: f["profiles"][k][...] for k in f["profiles"]} if "profiles" in f else {},
            lattice={k: float(v) for k, v in f["lattice"].attrs.items()},
            wall_time=float(f["timing"].attrs["total"]),
        )


def fluid_case(
    nx: int, ny: int, nz: int, walls: str, gradient: float, dx: float = DX, tau: float = 1.0
) -> dict[str, Any]:
    """A clear water-like fluid of nx x ny x nz nodes (tau 1 unless given)."""
    return {
        "name": "verify",
        "domain": {"length": nx * dx, "width": ny * dx, "depth": nz * dx},
        "lattice": {"dx": dx, "tau": tau},
        "fluid": {"density": RHO, "viscosity": NU, "pressure_gradient": gradient},
        "walls": {"type": walls},
        "run": {"steps": 1},
        "output": {"series_interval": 100, "profile_interval": 10**9, "profile_bins": ny},
    }


def suspension_case(
    n: tuple[int, int, int],
    positions: list[float],
    walls: str,
    gradient: float,
    steps: int,
    *,
    tau: float = 1.0,
    **particles: Any,
) -> dict[str, Any]:
    """A fluid of n nodes with explicit spheres (x, y, z, radius per sphere, m)."""
    case = fluid_case(*n, walls=walls, gradient=gradient, tau=tau)
    case["particles"] = {
        "density": RHO,
        "positions": positions,
        "contact": dict(CONTACT),
        **particles,
    }
    case["run"] = {"steps": steps}
    if tau > 1:  # a longer step: the DEM's (2.7) may need substeps
        case["dem"] = {"substeps": "auto"}
    case["output"] = {
        "series_interval": max(steps // 50, 1),
        "profile_interval": steps,
        "profile_bins": 8,
    }
    return case


# The cases: each rung returns its resolution, its error against the reference and its wall time


@dataclass
class Rung:
    resolution: float  # what the ladder refines (nodes across, a/dx, steps per contact)
    error: float  # relative, against the reference; signed
    wall_time: float  # s
    extra: dict[str, float] = field(default_factory=dict)


@dataclass
class Case:
    name: str
    title: str
    reference: str
    resolution: str  # what `resolution` counts
    ladders: dict[str, list[Any]]
    rung: Callable[[Any, Path], Rung]


def poiseuille(ny: int, folder: Path) -> Rung:
    """Plane Poiseuille flow between smooth walls (halfway bounce-back at y = 0 and W): the
    steady profile against u(y) = G y (W - y) / (2 rho nu), relative L2 error."""
    W, G = 6.4e-6, 1.0e5
    dx = W / ny
    case = fluid_case(4, ny, 4, walls="smooth", gradient=G, dx=dx)
    case["run"] = {"time": 1.5 * W * W / NU}  # slowest mode exp(-pi^2 nu t / W^2): e^-15
    case["output"]["series_interval"] = 1000
    out = solve(case, folder)
    y, u = out.profiles["y"], out.profiles["velocity"][-1]
    exact = G / (2 * RHO * NU) * y * (W - y)
    return Rung(ny, float(np.linalg.norm(u - exact) / np.linalg.norm(exact)), out.wall_time)


def shear_wave(ny: int, folder: Path) -> Rung:
    """u_x = U sin(k y) in a periodic box decays as exp(-nu k^2 t): the fitted decay rate against
    nu k^2, k = 2 pi / W, with W = ny dx at a fixed dx and tau (so the same lattice viscosity)."""
    dx = 0.2e-6
    W = ny * dx
    k = 2 * math.pi / W
    case = fluid_case(2, ny, 2, walls="none", gradient=0.0, dx=dx)
    case["fluid"]["initial"] = {"type": "shear_wave", "amplitude": 1.0e-3, "wavenumber": 1}
    case["run"] = {"time": 1.5 / (NU * k * k)}
    steps = round(1.5 / (NU * k * k) / (dx * dx / (6 * NU)))
    case["output"].update(series_interval=max(steps // 40, 1), profile_interval=max(steps // 40, 1))
    out = solve(case, folder)
    y, u = out.profiles["y"], out.profiles["velocity"]
    t = out.profiles["step"] * out.lattice["dt"]
    amplitude = 2 / len(y) * u @ np.sin(k * y)  # projection on the mode
    late = t > 0.2 * t[-1]  # past the start-up layer of the equilibrium initial state
    rate = -np.polyfit(t[late], np.log(amplitude[late]), 1)[0]
    return Rung(ny, float(rate / (NU * k * k) - 1), out.wall_time)


A_DEM, V_DEM = 1.0e-6, 0.05  # collision: radius (m), speed of each sphere (m/s)


def hertz_contact_time(young: float, poisson: float) -> float:
    """Duration of an elastic Hertz impact of two like spheres at approach speed 2 V (Hertz 1882;
    Johnson 1985, Contact mechanics, chapter 11): 2 (d_max / v) int_0^1 (1 - x^(5/2))^(-1/2) dx,
    d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), E* = E / (2 (1 - nu^2)), m* = m/2, R* = a/2."""
    estar = young / (2.0 * (1.0 - poisson**2))
    mstar, rstar, v = RHO * 4.0 / 3.0 * math.pi * A_DEM**3 / 2, A_DEM / 2, 2 * V_DEM
    d_max = (15.0 * mstar * v * v / (16.0 * estar * math.sqrt(rstar))) ** 0.4
    integral = 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)  # B(2/5, 1/2) / (5/2)
    return 2.0 * d_max / v * integral


def collision(steps_per_contact: int, folder: Path) -> Rung:
    """Two like spheres meet head on at 2 V, restitution 1 (no damping: beta = 0): the contact
    time against Hertz's, the ladder in dt_DEM = T_Hertz / steps_per_contact. The time is read
    from the overlap series (every step), each end extrapolated linearly to zero overlap; the
    rebound speed against the approach (restitution 1) goes in beside it."""
    t_hertz = hertz_contact_time(CONTACT["young_modulus"], CONTACT["poisson_ratio"])
    dt = t_hertz / steps_per_contact
    gap, box = 0.02e-6, 12.0e-6
    steps = round((gap / (2 * V_DEM) + 1.5 * t_hertz) / dt)
    case = {
        "name": "verify-collision",
        "domain": {"length": box, "width": box, "depth": box},
        "lattice": {"dx": DX},
        "walls": {"type": "none"},
        "particles": {
            "density": RHO,
            "positions": [5e-6, 6e-6, 6e-6, A_DEM, 5e-6 + 2 * A_DEM + gap, 6e-6, 6e-6, A_DEM],
            "velocities": [V_DEM, 0, 0, -V_DEM, 0, 0],
            "contact": {**CONTACT, "restitution": 1.0},
        },
        "dem": {"dt": dt},
        "run": {"steps": steps},
        "output": {"series_interval": 1},
    }
    out = solve(case, folder)
    t, d = out.series["time"], out.series["max_overlap"]
    inside = np.flatnonzero(d > 0)
    first, last = inside[0], inside[-1]
    start = t[first] - d[first] * (t[first + 1] - t[first]) / (d[first + 1] - d[first])
    end = t[last] + d[last] * (t[last] - t[last - 1]) / (d[last - 1] - d[last])
    e = out.series["kinetic_energy"]
    restitution = math.sqrt(e[-1] / e[0])
    return Rung(
        steps_per_contact,
        float((end - start) / t_hertz - 1),
        out.wall_time,
        {"restitution_error": restitution - 1},
    )


def sangani_acrivos_sc(phi: float) -> float:
    """Drag K = F / (6 pi mu a U) of a simple cubic array at volume fraction phi, U superficial:
    Hasimoto's (1959) series as extended by Sangani & Acrivos (1982), which Zick & Homsy (1982)
    confirm to 0.1% up to phi = 0.2."""
    c = phi ** (1.0 / 3.0)
    return 1.0 / (1.0 - 1.7601 * c + phi - 1.5593 * phi**2 + 3.9799 * c**8 - 3.0734 * c**10)


def steps_at(tau: float, steps_at_tau_one: float) -> int:
    """The steps that cover the physical time steps_at_tau_one covers at tau = 1: dt is
    c_s^2 (tau - 1/2) dx^2 / nu (2.4)."""
    return round(steps_at_tau_one * 0.5 / (tau - 0.5))


def drag_array(
    a_dx: float,
    folder: Path,
    radius: str | float = "contact",
    tau: float = 1.0,
    box: float = 3.25,
    decay: float = 1.0,
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Rung:
    """One fixed sphere in a periodic box of L = box a (3.25: phi = 0.122; 4: phi = 0.065) under
    G: in steady flow the sphere takes F = G L^3; K = F / (6 pi mu a U) against Sangani &
    Acrivos at the box's own phi (L is a whole number of nodes). radius is
    particles.hydrodynamic_radius; decay scales the run (1: the box's slowest viscous mode
    decayed some 40 times over; the same physical time at any tau). The sphere's centre is at
    the box's centre, moved by shift (dx): the nodes sit at cell centres, (i + 1/2) dx, so with
    no shift the centre is at a cell corner for even L / dx and on a node for odd."""
    n = round(box * a_dx)
    a, L, G = a_dx * DX, n * DX, 1.0e4
    steps = steps_at(tau, decay * max(2500, round(6.7 * n * n)))
    case = suspension_case(
        (n, n, n),
        [L / 2 + shift[0] * DX, L / 2 + shift[1] * DX, L / 2 + shift[2] * DX, a],
        "none",
        G,
        steps,
        tau=tau,
        fixed=True,
        hydrodynamic_radius=radius,
    )
    out = solve(case, folder)
    U = out.series["mean_velocity"]
    phi = 4.0 / 3.0 * math.pi * a**3 / L**3
    K = G * L**3 / (6.0 * math.pi * MU * a * U[-1])
    return Rung(
        a_dx,
        float(K / sangani_acrivos_sc(phi) - 1),
        out.wall_time,
        {"steady": float(abs(U[-1] / U[-2] - 1))},
    )


def suspension(a_dx: int, folder: Path, radius: str | float = "contact") -> Rung:
    """One neutrally buoyant sphere in a periodic box of L = 4 a (phi = 0.065) under G: fluid and
    particle must accelerate as one body, <u> = G t / rho (DESIGN.md 4). The fluid's fitted
    acceleration over the second half of the run against G / rho. radius is
    particles.hydrodynamic_radius."""
    n = 4 * a_dx
    a, L, G = a_dx * DX, n * DX, 1.0e5
    steps = n * n  # the relative motion of sphere and fluid has died out by then (a^2 / nu)
    case = suspension_case(
        (n, n, n), [L / 2, L / 2, L / 2, a], "none", G, steps, hydrodynamic_radius=radius
    )
    out = solve(case, folder)
    t, u = out.series["time"], out.series["mean_velocity"]
    late = t > 0.5 * t[-1]
    acceleration = np.polyfit(t[late], u[late], 1)[0]
    mp = RHO * 4.0 / 3.0 * math.pi * a**3
    particle = np.polyfit(t[late], out.series["momentum_x"][late] / mp, 1)[0]
    phi = 4.0 / 3.0 * math.pi * a**3 / L**3
    clear = fluid_case(n, n, n, walls="none", gradient=G)  # the same box without the sphere
    clear["run"] = {"steps": steps}
    fluid = solve(clear, folder / "clear")
    s = fluid.series
    return Rung(a_dx, float(acceleration / (G / RHO) - 1), out.wall_time, {
        "clear_fluid_error": float(np.max(np.abs(s["mean_velocity"] / (G * s["time"] / RHO) - 1))),
        "particle_error": float(particle / (G / RHO) - 1),
        "psm_mass_error": float(acceleration / (G / (RHO * (1 + phi))) - 1),  # solver/PSM.md
    })  # fmt: skip


def faxen_quarter(ratio: float) -> float:
    """Drag F / (6 pi mu a U) of a sphere translating parallel to two plane walls with its centre
    at a quarter of the gap, l the distance to the nearer wall, ratio = a / l (Faxen 1923, as
    given by Happel & Brenner 1965, Low Reynolds number hydrodynamics, section 7-4):
    1 / (1 - 0.6526 (a/l) + 0.1475 (a/l)^3 - 0.131 (a/l)^4 - 0.0644 (a/l)^5)."""
    return 1.0 / (1.0 - 0.6526 * ratio + 0.1475 * ratio**3 - 0.131 * ratio**4 - 0.0644 * ratio**5)


def settling(a_dx: float, folder: Path, radius: str | float = "contact", tau: float = 1.0) -> Rung:
    """A sphere of density 2 rho settling along x between smooth walls W = 8 a apart, centre at
    y = W / 4 (a / l = 1/2), in a periodic cell of X = Z = 12 a (the paper's figure 3 benchmark).
    Terminal velocity against Faxen's, U = F / (6 pi mu a K_Faxen).

    The periodic images move the sphere by about +-0.9 a W K / (X Z) of U, the leading term of
    the Hele-Shaw far field (a Stokeslet between walls is a 2D source dipole beyond W): with the
    net force per cell free, it drives a mean flow that carries the sphere; with that force
    balanced by a pressure gradient on the whole cell (no mean flow), the backflow slows it by as
    much. The rung runs both and takes the mean of their mobilities U / F, in which that term
    cancels. Measured at a/dx = 4 against Faxen: +29.9% and +0.4% at X = Z = 8 a, +16.5% and
    +3.4% at 12 a, +12.9% and +5.5% at 16 a (half-differences 14.7%, 6.6%, 3.7%: as 1 / (X Z));
    the means +15.2%, +10.0%, +9.2%, closing in geometrically (the walls screen the rest), so
    about 0.9% of the mean at X = 12 a is the cell's and not the lattice's. radius is
    particles.hydrodynamic_radius; at any tau the run covers the same physical time at the same
    Reynolds number."""
    a = a_dx * DX
    ny, n = 8 * a_dx, 12 * a_dx
    W, L = ny * DX, n * DX
    vp = 4.0 / 3.0 * math.pi * a**3
    mp = 2 * RHO * vp
    u_target = 4.0e-3 / a_dx * DX / DT_FLUID  # m/s: Re = U a / nu = 0.024
    g = 6 * math.pi * MU * a * u_target / mp
    steps = steps_at(tau, 5.0 * W * W / (math.pi**2 * NU) / DT_FLUID)  # five decay times across W

    def solve_one(balanced: bool) -> tuple[float, float, float]:
        """(mobility U / F, the last tenth's relative drift, wall time) of one of the two cells."""
        gradient = -mp * g / (L * W * L) if balanced else 0.0
        case = suspension_case(
            (n, ny, n),
            [L / 2, W / 4, L / 2, a],
            "smooth",
            gradient,
            steps,
            tau=tau,
            gravity=[g, 0.0, 0.0],
            hydrodynamic_radius=radius,
        )
        case["particles"]["density"] = 2 * RHO
        out = solve(case, folder / ("balanced" if balanced else "free"))
        U = out.series["momentum_x"] / mp
        drag = mp * g + gradient * vp  # less the imposed gradient's share on the sphere
        # drift: over the last tenth of a decay time
        return U[-1] / drag, float(abs(U[-1] / U[-2] - 1)), out.wall_time

    with ThreadPoolExecutor(max_workers=2 if JOBS > 1 else 1) as pool:
        cells = list(pool.map(solve_one, (False, True)))
    mobility = [c[0] for c in cells]
    drift = [c[1] for c in cells]
    wall = sum(c[2] for c in cells)
    U_faxen = 1.0 / (6 * math.pi * MU * a * faxen_quarter(a / (W / 4)))
    return Rung(a_dx, float(np.mean(mobility) / U_faxen - 1), wall, {
        "free_error": float(mobility[0] / U_faxen - 1),
        "balanced_error": float(mobility[1] / U_faxen - 1),
        "unsteady": max(drift),
    })  # fmt: skip


def calibrated(rung: Callable[[Any, Path], Rung]) -> Callable[[Any, Path], Rung]:
    """The rung with particles.hydrodynamic_radius: calibrated (solver/PSM.md)."""
    return lambda step, folder: rung(step, folder, radius="calibrated")


CASES = [
    Case("poiseuille", "Poiseuille, smooth walls", "G y (W - y) / (2 rho nu), L2", "nodes across W",
         {"reduced": [8, 16, 32], "full": [8, 16, 32, 64, 128]}, poiseuille),
    Case("shear_wave", "decaying shear wave", "decay rate nu k^2", "nodes per wavelength",
         {"reduced": [16, 32, 64], "full": [16, 32, 64, 128, 256]}, shear_wave),
    Case("collision", "binary collision (DEM dt)", "Hertz contact time", "DEM steps per contact",
         {"reduced": [10, 20, 40, 80], "full": [10, 20, 40, 80, 160, 320]}, collision),
    Case("drag_array", "fixed sphere, simple cubic array", "Sangani & Acrivos (1982) K", "a/dx",
         {"reduced": [4, 8], "full": [4, 8, 12, 16]}, drag_array),
    Case("drag_array_calibrated", "the same, calibrated hydrodynamic radius",
         "Sangani & Acrivos (1982) K", "a/dx",
         {"reduced": [4, 8], "full": [4, 8, 12, 16]}, calibrated(drag_array)),
    Case("suspension", "suspension under G, periodic", "<u> = G t / rho", "a/dx",
         {"reduced": [3, 4], "full": [3, 4, 6, 8]}, suspension),
    Case("settling", "sphere settling between walls", "Faxen (1923), quarter gap", "a/dx",
         {"reduced": [4, 5, 6], "full": [4, 5, 6, 7]}, settling),
    Case("settling_calibrated", "the same, calibrated hydrodynamic radius",
         "Faxen (1923), quarter gap", "a/dx",
         {"reduced": [4, 5], "full": [4, 5, 6, 7]}, calibrated(settling)),
]  # fmt: skip


# Orders, the needed resolution and the report


def fit(x: np.ndarray, err: np.ndarray) -> tuple[float, float]:
    """Least squares log|err| = c + s log x, returns (s, c); x = 1/resolution makes s the order."""
    s, c = np.polyfit(np.log(x), np.log(np.abs(err)), 1)
    return float(s), float(c)


def self_convergence(res: np.ndarray, err: np.ndarray) -> dict[str, float] | None:
    """The order p at which the rungs close on a limit, whatever the reference: the least-squares
    fit e = e_inf + k h^p, h = 1 / resolution, over p from 0.5 to 6 in steps of 0.01 (for three
    rungs, the p that passes through them, to that step).
    e_inf is the error the ladder converges to: the reference's own error and whatever the
    ladder holds fixed (a periodic cell, say), not the lattice's. None below three rungs."""
    if len(res) < 3:
        return None
    h = 1.0 / np.asarray(res, dtype=float)
    best = None
    for p in np.arange(0.5, 6.0 + 1e-9, 0.01):
        A = np.column_stack([np.ones_like(h), h**p])
        coef = np.linalg.lstsq(A, err, rcond=None)[0]
        worst = float(np.max(np.abs(err - A @ coef)))
        if best is None or worst < best[0]:
            best = (worst, float(p), float(coef[0]))
    worst, p, limit = best
    return {"order": p, "limit": limit, "residual": worst}


def summarise(case: Case, rungs: list[Rung]) -> dict[str, Any]:
    res = np.array([r.resolution for r in rungs], dtype=float)
    signed = np.array([r.error for r in rungs])
    err = np.abs(signed)
    seconds = np.array([r.wall_time for r in rungs])
    order, c_res = fit(1.0 / res, err)
    slope_time, c_time = fit(seconds, err)
    pairwise = [
        float(math.log(err[i] / err[i + 1]) / math.log(res[i + 1] / res[i]))
        for i in range(len(rungs) - 1)
    ]
    needed = []
    for target in TARGETS:
        row: dict[str, Any] = {"target": target}
        measured = [r for r in rungs if abs(r.error) <= target]
        if measured:
            row["measured"] = {
                "resolution": measured[0].resolution,
                "wall_time": measured[0].wall_time,
            }
        if order > 0.5 and slope_time < 0:  # the error falls: invert the fitted lines
            row["fitted"] = {
                "resolution": float((target / math.exp(c_res)) ** (-1.0 / order)),
                "wall_time": float((target / math.exp(c_time)) ** (1.0 / slope_time)),
            }
        needed.append(row)
    return {
        "name": case.name,
        "title": case.title,
        "reference": case.reference,
        "resolution": case.resolution,
        "rungs": [asdict(r) for r in rungs],
        "order": order,
        "pairwise_orders": pairwise,
        "self_convergence": self_convergence(res, signed),
        "error_vs_time_slope": slope_time,
        "needed": needed,
    }


def machine() -> str:
    for line in subprocess.run(
        ["lscpu"], capture_output=True, text=True, check=False
    ).stdout.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def plot(summaries: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    for s in summaries:
        seconds = [r["wall_time"] for r in s["rungs"]]
        err = [abs(r["error"]) for r in s["rungs"]]
        ax.loglog(
            seconds, err, "o-", label=f"{s['title']} (order {round(s['order'], 2) + 0.0:.2f})"
        )
    ax.set_xlabel("wall time of the run, one core (s)")
    ax.set_ylabel("|relative error| against the reference")
    ax.set_title("lbdem verification: error against run time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cell(row: dict[str, Any]) -> str:
    """One cell of the needed-resolution table: measured rung if one meets it, else the fit."""
    if "measured" in row:
        m = row["measured"]
        return f"{m['resolution']:g}, {m['wall_time']:.3g} s (measured)"
    if "fitted" in row:
        f = row["fitted"]
        return f"{f['resolution']:.3g}, {f['wall_time']:.3g} s (fitted, beyond the ladder)"
    return "not reached (the error does not fall)"


def markdown(summaries: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    lines = [
        f"# Verification: error against run time ({meta['ladder']} ladder)",
        "",
        f"Machine: {meta['machine']}, one rank per run, {meta.get('jobs', 1)} run(s) at once. "
        f"Date: {meta['date']}. Total wall time of the runs: "
        f"{meta['total_wall_time']:.0f} s (the solver's own /timing total; the driver took "
        f"{meta['elapsed']:.0f} s). Produced by `make verify` (cases/verification/verify.py).",
        "",
        "![error against run time](error_vs_time.png)",
        "",
        "## Rungs",
        "",
    ]
    for s in summaries:
        pairwise = ", ".join(f"{round(p, 2) + 0.0:.2f}" for p in s["pairwise_orders"])
        sc = s.get("self_convergence")
        own_limit = (
            f" Against their own limit (e = e_inf + k h^p) the rungs converge at order "
            f"{sc['order']:.2f}, to e_inf = {sc['limit']:+.2%} "
            f"(worst residual {sc['residual']:.1e})."
            if sc
            else ""
        )
        lines += [
            f"### {s['title']} (`{s['name']}`), against {s['reference']}",
            "",
            f"Fitted order {round(s['order'], 2) + 0.0:.2f} (pairwise: {pairwise}); "
            f"error against wall time slope {s['error_vs_time_slope']:.2f}.{own_limit}",
            "",
            f"| {s['resolution']} | error | wall time (s) | more |",
            "|---:|---:|---:|---|",
        ]
        for r in s["rungs"]:
            more = ", ".join(f"{k} {v:.3g}" for k, v in r["extra"].items())
            lines.append(
                f"| {r['resolution']:g} | {r['error']:+.3e} | {r['wall_time']:.3g} | {more} |"
            )
        lines.append("")
    lines += [
        "## The resolution a given accuracy needs, and its cost",
        "",
        "Each cell: the resolution and the wall time of one run on one core. *measured*: the "
        "coarsest rung that meets the accuracy and its measured time; *fitted*: from the fitted "
        "error-against-resolution and error-against-time lines, extrapolated beyond the ladder.",
        "",
        "| case | resolution | " + " | ".join(f"{t:g} ({t:.1%})" for t in TARGETS) + " |",
        "|---|---|" + "---|" * len(TARGETS),
    ]
    for s in summaries:
        lines.append(
            f"| {s['title']} | {s['resolution']} | "
            + " | ".join(cell(r) for r in s["needed"])
            + " |"
        )
    return "\n".join(lines) + "\n"


def run_ladder(
    ladder: str, out: Path, only: list[str] | None = None, jobs: int = 1
) -> list[dict[str, Any]]:
    """Run every case's ladder and write report.md, results.json, results.csv and the plot.

    jobs > 1 runs that many rungs at once (each one rank): the errors are the same, the wall
    times are those of a shared machine (make test's reduced ladder; make verify runs one)."""
    global JOBS
    JOBS = jobs
    start = datetime.now(UTC)
    out.mkdir(parents=True, exist_ok=True)
    cases = [c for c in CASES if not only or c.name in only]
    tasks = [(case, step) for case in cases for step in case.ladders[ladder]]

    def run(task: tuple[Case, Any]) -> Rung:
        case, step = task
        rung = case.rung(step, out / "runs" / case.name / f"{step}")
        print(  # noqa: T201
            f"verify: {case.name} {step}: error {rung.error:+.3e}, {rung.wall_time:.2f} s",
            flush=True,
        )
        return rung

    # The finest rungs first, so that the longest do not start last.
    order = sorted(range(len(tasks)), key=lambda i: -tasks[i][0].ladders[ladder].index(tasks[i][1]))
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {i: pool.submit(run, tasks[i]) for i in order}
        rungs = [futures[i].result() for i in range(len(tasks))]
    summaries, k = [], 0
    for case in cases:
        n = len(case.ladders[ladder])
        summaries.append(summarise(case, rungs[k : k + n]))
        k += n
    meta = {
        "ladder": ladder,
        "machine": machine(),
        "date": start.strftime("%Y-%m-%d %H:%M UTC"),
        "total_wall_time": sum(r["wall_time"] for s in summaries for r in s["rungs"]),
        "elapsed": (datetime.now(UTC) - start).total_seconds(),
        "jobs": jobs,
    }
    (out / "results.json").write_text(json.dumps({"meta": meta, "cases": summaries}, indent=1))
    write_report(summaries, meta, out)
    return summaries


def write_report(summaries: list[dict[str, Any]], meta: dict[str, Any], out: Path) -> None:
    """results.csv, the plot and report.md from the summaries."""
    with (out / "results.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "resolution", "error", "wall_time_s"])
        for s in summaries:
            for r in s["rungs"]:
                w.writerow([s["name"], r["resolution"], r["error"], r["wall_time"]])
    plot(summaries, out / "error_vs_time.png")
    (out / "report.md").write_text(markdown(summaries, meta))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ladder", choices=["reduced", "full"], default="full")
    parser.add_argument("--out", type=Path, default=None, help="default: out/verify/LADDER")
    parser.add_argument("--only", nargs="*", help="case names to run (default: all)")
    parser.add_argument("--jobs", type=int, default=1, help="rungs at once (wall times shared)")
    parser.add_argument("--report-only", action="store_true", help="rewrite from results.json")
    args = parser.parse_args()
    out = args.out or REPO / "out" / "verify" / args.ladder
    if args.report_only:
        saved = json.loads((out / "results.json").read_text())
        cases = {c.name: c for c in CASES}
        summaries = [
            summarise(cases[s["name"]], [Rung(**r) for r in s["rungs"]]) for s in saved["cases"]
        ]
        write_report(summaries, saved["meta"], out)
        return 0
    if not SOLVER.exists():
        sys.exit(f"{SOLVER} is missing: run `make build` first")
    run_ladder(args.ladder, out, args.only, args.jobs)
    print(f"verify: report in {out / 'report.md'}")  # noqa: T201
    return 0


if __name__ == "__main__":
    sys.exit(main())
