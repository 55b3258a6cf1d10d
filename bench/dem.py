"""DEM benchmark (`make bench`): particle-steps per second of a dense dry scene (phi = 0.5, about
1e4 particles of the paper's Weibull P2, packed, then given random velocities, between rough walls) on one rank
and on two, their ratio, and the time to pack the paper's domain (64 x 100 x 38 um) at
phi = 0.55. Prints one JSON object and writes bench/results/dem.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
ENV = {
    **os.environ,
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
}
P2 = {
    "type": "weibull",
    "shape": 1.0,
    "scale": 1.3e-6,
    "min_radius": 1.0e-6,
    "max_radius": 3.9e-6,
    "radius_step": 0.1e-6,
}


def case(length: float, width: float, depth: float, phi: float, steps: int, gravity: float) -> dict:
    return {
        "name": "bench-dem",
        "domain": {"length": length, "width": width, "depth": depth},
        "lattice": {"dx": 0.4e-6},
        "walls": {"type": "rough"},
        "particles": {
            "density": 1000.0,
            "volume_fraction": phi,
            "seed": 1,
            "psd": P2,
            "contact": {
                "young_modulus": 1.0e7,
                "poisson_ratio": 0.3,
                "restitution": 0.8,
                "friction": 0.5,
            },
            "gravity": [0.0, -gravity, 0.0],
        },
        "dem": {"dt": 2.667e-8},
        "run": {"steps": steps},
        "output": {"series_interval": 100},
    }


def run(c: dict, ranks: int, workdir: Path) -> dict:
    path = workdir / f"{c['name']}{ranks}.yaml"
    path.write_text(yaml.safe_dump(c))
    output = workdir / f"{c['name']}{ranks}.h5"
    cmd = [
        "mpirun",
        "--bind-to",
        "core",
        "-n",
        str(ranks),
        str(SOLVER),
        str(path),
        "-output",
        str(output),
    ]
    proc = subprocess.run(cmd, cwd=workdir, env=ENV, capture_output=True, text=True, check=True)
    start = json.loads(next(line for line in proc.stdout.splitlines() if '"start"' in line))
    with h5py.File(output, "r") as f:
        t = {k: float(v) for k, v in f["timing"].attrs.items() if k != "unit"}
        contacts = float(f["series"]["contacts"][-1])
    return {
        "ranks": ranks,
        "particles": start["particles"],
        "steps": c["run"]["steps"],
        "particle_steps_per_second": t["particle_steps_per_second"],
        "seconds": t["total"],
        "force_fraction": t["dem_force"] / t["total"],
        "exchange_fraction": t["dem_exchange"] / t["total"],
        "contacts_at_end": contacts,
        "packing_seconds": start["packing_seconds"],
    }


def agitated(packed: dict, workdir: Path) -> dict:
    """The packing of `packed` as explicit particles with random velocities (0.05 m/s rms per
    component), so that the benchmark steps a dense scene full of collisions."""
    c = {**packed, "output": {"series_interval": 1, "snapshot_interval": 1}}
    c["run"] = {"steps": 1}
    c["name"] = "bench-pack"
    path = workdir / "pack.yaml"
    path.write_text(yaml.safe_dump(c))
    output = workdir / "pack.h5"
    subprocess.run(
        [str(SOLVER), str(path), "-output", str(output)],
        cwd=workdir,
        env=ENV,
        capture_output=True,
        check=True,
    )
    with h5py.File(output, "r") as f:
        x = f["snapshots/particles/position"][0]
        a = f["snapshots/particles/radius"][...]
    rng = np.random.default_rng(1)
    v = rng.normal(0.0, 0.05, x.shape)
    d = {**packed, "name": "bench-dem"}
    d["particles"] = {
        k: w for k, w in packed["particles"].items() if k not in ("volume_fraction", "seed", "psd")
    }
    d["particles"]["positions"] = np.hstack([x, a[:, None]]).ravel().tolist()
    d["particles"]["velocities"] = v.ravel().tolist()
    return d


def main() -> int:
    paper = case(64e-6, 100e-6, 38e-6, 0.55, 1, 0.0)
    with tempfile.TemporaryDirectory() as tmp:
        dense = agitated(
            case(128e-6, 100e-6, 76e-6, 0.5, 400, 0.0), Path(tmp)
        )  # about 1e4 particles
        one = max(
            (run(dense, 1, Path(tmp)) for _ in range(3)),
            key=lambda r: r["particle_steps_per_second"],
        )
        two = max(
            (run(dense, 2, Path(tmp)) for _ in range(3)),
            key=lambda r: r["particle_steps_per_second"],
        )
        pack = run(paper, 1, Path(tmp))
    report = {
        "scene": "dry, Weibull P2 (1-3.9 um), phi = 0.5, rough walls, dt = 2.667e-8 s, random velocities 0.05 m/s",
        "one_rank": one,
        "two_ranks": two,
        "two_over_one_ranks": two["particle_steps_per_second"] / one["particle_steps_per_second"],
        "packing_paper_domain_phi_055": {
            "particles": pack["particles"],
            "seconds": pack["packing_seconds"],
        },
    }
    out = REPO / "bench" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "dem.json").write_text(json.dumps(report, indent=2) + "\n")
    json.dump(report, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
