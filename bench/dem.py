"""DEM benchmark (`make bench`): lbdem against LIGGGHTS 3.8 (Debian's `liggghts`) on the same
dense dry scene (issue 12): 10,648 equal spheres of radius 1 um at phi = 0.50 in a periodic cube,
Hertz-Mindlin with tangential history and friction (E = 10 MPa, nu = 0.3, e = 0.8, mu = 0.5),
rho = 1000 kg/m^3, dt = 1 ns, the packing of lbdem's own random packing given random velocities
(0.05 m/s rms per component), neighbour skin 0.1 um in both codes, 4000 steps of the step loop.
Both codes read the same positions and velocities (LIGGGHTS from a data file written from them).

Prints one JSON object and writes bench/results/dem.json: particle-steps per second of each code
on one rank and on two (every run, the best and the median), the ratios, the kinetic energy of
both codes at the end (the same scene: close, not equal, as the codes' tangential springs differ
in detail), the machine (lscpu model) and the date; and the time to pack the paper's domain
(64 x 100 x 38 um, P2) at phi = 0.55. LIGGGHTS is installed with apt-get when it is missing
(the Makefile's bench target does so too); without it the comparison is reported as missing.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ENV, REPO, SOLVER, timed_run  # noqa: E402

REPEATS = int(os.environ.get("BENCH_DEM_REPEATS", "5"))
N = 10648  # 22^3
RADIUS = 1.0e-6
PHI = 0.5
DENSITY = 1000.0
CONTACT = {"young_modulus": 1.0e7, "poisson_ratio": 0.3, "restitution": 0.8, "friction": 0.5}
DT = 1.0e-9
SKIN = 0.1e-6
STEPS = 4000
VRMS = 0.05
BOX = (N * 4.0 / 3.0 * math.pi * RADIUS**3 / PHI) ** (1.0 / 3.0)  # 44.68 um
DX = BOX / 112  # the lattice only decomposes a dry scene
P2 = {
    "type": "weibull",
    "shape": 1.0,
    "scale": 1.3e-6,
    "min_radius": 1.0e-6,
    "max_radius": 3.9e-6,
    "radius_step": 0.1e-6,
}


def machine() -> str:
    out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    model = re.search(r"Model name:\s*(.+)", out)
    cpus = re.search(r"^CPU\(s\):\s*(\d+)", out, re.M)
    name = model.group(1).strip() if model else "unknown CPU"
    return f"{name}, {cpus.group(1) if cpus else '?'} CPUs"


def packed(workdir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions and radii of lbdem's random packing of the scene (one step, one snapshot)."""
    case = {
        "name": "bench-pack",
        "domain": {"length": BOX, "width": BOX, "depth": BOX},
        "lattice": {"dx": DX},
        "walls": {"type": "none"},
        "particles": {
            "density": DENSITY,
            "volume_fraction": PHI,
            "seed": 1,
            "psd": {"type": "monodisperse", "radius": RADIUS},
            "contact": CONTACT,
        },
        "dem": {"dt": DT},
        "run": {"steps": 1},
        "output": {"series_interval": 1, "snapshot_interval": 1},
    }
    path = workdir / "pack.yaml"
    path.write_text(yaml.safe_dump(case))
    out = workdir / "pack.h5"
    subprocess.run(
        [str(SOLVER), str(path), "-output", str(out)],
        cwd=workdir,
        env=ENV,
        capture_output=True,
        check=True,
    )
    with h5py.File(out, "r") as f:
        x = f["snapshots/particles/position"][0]
        a = f["snapshots/particles/radius"][...]
    assert len(a) == N, len(a)
    return x, a


def lbdem_case(x: np.ndarray, a: np.ndarray, v: np.ndarray) -> dict:
    return {
        "name": "bench-dem",
        "domain": {"length": BOX, "width": BOX, "depth": BOX},
        "lattice": {"dx": DX},
        "walls": {"type": "none"},
        "particles": {
            "density": DENSITY,
            "contact": CONTACT,
            "positions": np.hstack([x, a[:, None]]).ravel().tolist(),
            "velocities": v.ravel().tolist(),
        },
        "dem": {"dt": DT, "skin": SKIN},
        "run": {"steps": STEPS},
        "output": {"series_interval": 1000},
    }


def liggghts_input(x: np.ndarray, a: np.ndarray, v: np.ndarray, workdir: Path) -> Path:
    """The same particles as a LIGGGHTS data file (atom_style granular: id type diameter density
    x y z; velocities: id vx vy vz wx wy wz) and its input script."""
    lines = [
        "lbdem bench: the same packing and velocities",
        "",
        f"{len(a)} atoms",
        "1 atom types",
        "",
        *(f"0 {BOX!r} {lo} {hi}" for lo, hi in (("xlo", "xhi"), ("ylo", "yhi"), ("zlo", "zhi"))),
        "",
        "Atoms",
        "",
    ]
    lines += [
        f"{i + 1} 1 {float(2 * r)!r} {DENSITY!r} {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}"
        for i, (p, r) in enumerate(zip(x, a, strict=True))
    ]
    lines += ["", "Velocities", ""]
    lines += [
        f"{i + 1} {float(q[0])!r} {float(q[1])!r} {float(q[2])!r} 0 0 0" for i, q in enumerate(v)
    ]
    (workdir / "data.lmp").write_text("\n".join(lines) + "\n")
    script = f"""atom_style granular
atom_modify map array
boundary p p p
newton off
communicate single vel yes
units si
read_data data.lmp
neighbor {SKIN!r} bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype {CONTACT["young_modulus"]!r}
fix m2 all property/global poissonsRatio peratomtype {CONTACT["poisson_ratio"]!r}
fix m3 all property/global coefficientRestitution peratomtypepair 1 {CONTACT["restitution"]!r}
fix m4 all property/global coefficientFriction peratomtypepair 1 {CONTACT["friction"]!r}
pair_style gran model hertz tangential history
pair_coeff * *
timestep {DT!r}
fix integr all nve/sphere
thermo_style custom step atoms ke
thermo_modify format float %.10g
thermo 1000
run {STEPS}
"""
    path = workdir / "in.bench"
    path.write_text(script)
    return path


def run_lbdem(case: dict, ranks: int, workdir: Path) -> dict:
    t, result = timed_run(case, ranks, workdir, output=f"dem{ranks}")
    with h5py.File(result, "r") as f:
        s = f["series"]
        return {
            "particle_steps_per_second": t["particle_steps_per_second"],
            "seconds": t["total"],
            "force_fraction": t["dem_force"] / t["total"],
            "exchange_fraction": t["dem_exchange"] / t["total"],
            "contacts_at_end": float(s["contacts"][-1]),
            "kinetic_energy_start": float(s["kinetic_energy"][0]),
            "kinetic_energy_end": float(s["kinetic_energy"][-1]),
        }


def liggghts_binary() -> str | None:
    """liggghts, installed with apt-get where it is missing and this runs as root."""
    found = shutil.which("liggghts")
    if found or os.geteuid() != 0:
        return found
    subprocess.run(
        ["apt-get", "install", "-y", "-q", "liggghts"],
        env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
        capture_output=True,
        check=False,
    )
    return shutil.which("liggghts")


def run_liggghts(binary: str, script: Path, ranks: int) -> dict:
    cmd = [
        "mpirun",
        "--bind-to",
        "core",
        "-n",
        str(ranks),
        binary,
        "-in",
        script.name,
        "-log",
        "none",
    ]
    out = subprocess.run(
        cmd, cwd=script.parent, env=ENV, capture_output=True, text=True, check=True
    ).stdout
    loop = re.search(
        r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms", out
    )
    if not loop:
        raise RuntimeError(f"LIGGGHTS printed no loop time:\n{out[-2000:]}")
    seconds, steps, atoms = float(loop.group(1)), int(loop.group(2)), int(loop.group(3))
    thermo = re.findall(rf"^\s*{STEPS}\s+{atoms}\s+([0-9.eE+-]+)\s*$", out, re.M)
    return {
        "particle_steps_per_second": steps * atoms / seconds,
        "seconds": seconds,
        "kinetic_energy_end": float(thermo[-1]) if thermo else None,
    }


def summary(runs: list[dict]) -> dict:
    rates = [r["particle_steps_per_second"] for r in runs]
    return {
        "best": max(rates),
        "median": statistics.median(rates),
        "worst": min(rates),
        "runs": rates,
        "last": runs[-1],
    }


def packing_paper_domain(workdir: Path) -> dict:
    case = {
        "name": "bench-pack-paper",
        "domain": {"length": 64e-6, "width": 100e-6, "depth": 38e-6},
        "lattice": {"dx": 0.4e-6},
        "walls": {"type": "rough"},
        "particles": {
            "density": DENSITY,
            "volume_fraction": 0.55,
            "seed": 1,
            "psd": P2,
            "contact": CONTACT,
        },
        "dem": {"dt": 2.667e-8},
        "run": {"steps": 1},
        "output": {"series_interval": 1},
    }
    path = workdir / "paper.yaml"
    path.write_text(yaml.safe_dump(case))
    proc = subprocess.run(
        [str(SOLVER), str(path), "-output", str(workdir / "paper.h5")],
        cwd=workdir,
        env=ENV,
        capture_output=True,
        text=True,
        check=True,
    )
    start = json.loads(next(line for line in proc.stdout.splitlines() if '"start"' in line))
    return {"particles": start["particles"], "seconds": start["packing_seconds"]}


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        x, a = packed(work)
        v = np.random.default_rng(1).normal(0.0, VRMS, x.shape)
        case = lbdem_case(x, a, v)
        binary = liggghts_binary()
        script = liggghts_input(x, a, v, work) if binary else None
        runs: dict[str, list[dict]] = {
            "lbdem_1": [],
            "lbdem_2": [],
            "liggghts_1": [],
            "liggghts_2": [],
        }
        for _ in range(REPEATS):  # interleaved, so that both codes meet the same load
            runs["lbdem_1"].append(run_lbdem(case, 1, work))
            if binary and script:
                runs["liggghts_1"].append(run_liggghts(binary, script, 1))
            runs["lbdem_2"].append(run_lbdem(case, 2, work))
            if binary and script:
                runs["liggghts_2"].append(run_liggghts(binary, script, 2))
        pack = packing_paper_domain(work)
    report: dict = {
        "scene": (
            f"dry, {N} equal spheres a = 1 um, phi = {PHI}, periodic cube {BOX * 1e6:.3f} um, "
            "Hertz-Mindlin with history and friction (E = 10 MPa, e = 0.8, mu = 0.5), dt = 1 ns, "
            f"random velocities {VRMS} m/s rms, skin 0.1 um, {STEPS} steps"
        ),
        "machine": machine(),
        "date": datetime.date.today().isoformat(),
        "repeats": REPEATS,
        "lbdem_one_rank": summary(runs["lbdem_1"]),
        "lbdem_two_ranks": summary(runs["lbdem_2"]),
        "packing_paper_domain_phi_055": pack,
    }
    one, two = report["lbdem_one_rank"], report["lbdem_two_ranks"]
    report["lbdem_two_over_one_rank"] = {k: two[k] / one[k] for k in ("best", "median")}
    # each repeat's two-rank run follows its one-rank run: their ratio sees one host speed
    paired = [t / o for o, t in zip(one["runs"], two["runs"], strict=True)]
    report["lbdem_two_over_one_rank"]["median_of_pairs"] = statistics.median(paired)
    if runs["liggghts_1"]:
        lig1, lig2 = summary(runs["liggghts_1"]), summary(runs["liggghts_2"])
        report["liggghts_one_rank"] = lig1
        report["liggghts_two_ranks"] = lig2
        report[
            "ratios"
        ] = {  # lbdem over LIGGGHTS's one rank: the goals are >= 1 and >= 1.8
            "lbdem_one_rank_over_liggghts_one_rank": {
                k: one[k] / lig1[k] for k in ("best", "median")
            },
            "lbdem_two_ranks_over_liggghts_one_rank": {
                k: two[k] / lig1[k] for k in ("best", "median")
            },
            "lbdem_two_ranks_over_liggghts_two_ranks": {
                k: two[k] / lig2[k] for k in ("best", "median")
            },
        }
    else:
        report["liggghts_one_rank"] = None
        report["ratios"] = "liggghts not found (apt-get install liggghts)"
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "dem.json").write_text(json.dumps(report, indent=2) + "\n")
    sys.stdout.write(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
