"""The peer codes a user would otherwise pick for lbdem's fluid benchmark case (issue 13):
lbmpy and Palabos on the same lattice, MLUPS of the whole time loop, one core.

The case: D3Q27 BGK (SRT), tau = 1, Guo forcing with a uniform body force 1e-6 (lattice
units) along x, 96 x 96 x 96 nodes, fully periodic, double precision, one thread / one rank.
MLUPS = 96^3 * steps / seconds of `steps` steps timed after a warm-up (code generation,
compilation and set-up untimed). Every run is pinned to one core (taskset -c CORE).

Install (Debian 12; root):
    apt-get install -y libplb-dev libopenmpi-dev openmpi-bin   # Palabos 1.5r1 (1.5~r1+repack1-5),
                                                              # built with MPI: compiled with mpicxx
    pip install lbmpy==2.0 pystencils==2.0 py-cpuinfo==9.0.0   # lbmpy 2.1.x needs Python >= 3.12;
                                                              # py-cpuinfo lets pystencils find
                                                              # AVX-512

The Palabos program is compiled once into bench/results/peers/ (git-ignored), again only when
its source changes, with
    mpicxx -O3 -march=native -DPLB_MPI_PARALLEL -I/usr/include/palabos -I/usr/include/eigen3 \
        bench/peers/palabos_fluid.cpp -o bench/results/peers/palabos_fluid -lplb -ltinyxml

Usage: python bench/peers/peers.py [--repeats 5] [--core 1] [--lbmpy-options aa_simd,pull]
prints one JSON object (and writes bench/results/peers.json); or import and call measure().
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
BUILD_DIR = REPO / "bench" / "results" / "peers"
PALABOS_SOURCE = HERE / "palabos_fluid.cpp"
LBMPY_SCRIPT = HERE / "lbmpy_fluid.py"
PALABOS_PACKAGE = "libplb-dev"

# lbmpy's option sets (see lbmpy_fluid.py), in the order a performance-minded user tries them
LBMPY_OPTION_SETS = ("pull", "pull_simd", "pull_simd_nt", "pull_builtin", "aa", "aa_simd")

N = 96
LBMPY_STEPS, LBMPY_WARMUP = 30, 4  # about 1-3 s per timed run
PALABOS_STEPS, PALABOS_WARMUP = 30, 4  # about 4 s per run

# one thread everywhere; OpenMPI's singleton start (no mpirun) as root
ENV = {
    **os.environ,
    "OMP_NUM_THREADS": "1",
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
}


def machine() -> str:
    for line in subprocess.run(
        ["lscpu"], capture_output=True, text=True, check=False
    ).stdout.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def debian_version(package: str) -> str | None:
    done = subprocess.run(
        ["dpkg-query", "-W", "-f=${Version}", package], capture_output=True, text=True, check=False
    )
    return done.stdout.strip() if done.returncode == 0 else None


def build_palabos() -> Path:
    """Compile palabos_fluid.cpp against Debian's libplb; reuse the binary while the source
    and the package version are unchanged."""
    version = debian_version(PALABOS_PACKAGE)
    if version is None:
        raise RuntimeError(
            f"{PALABOS_PACKAGE} is not installed: apt-get install -y {PALABOS_PACKAGE} "
            "libopenmpi-dev"
        )
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    binary = BUILD_DIR / "palabos_fluid"
    stamp = BUILD_DIR / "palabos_fluid.stamp"
    key = hashlib.sha256(PALABOS_SOURCE.read_bytes() + version.encode()).hexdigest()
    if binary.exists() and stamp.exists() and stamp.read_text() == key:
        return binary
    command = [
        "mpicxx",
        "-O3",
        "-march=native",
        "-DPLB_MPI_PARALLEL",
        f'-DPLB_DEBIAN_VERSION="{version}"',
        "-I/usr/include/palabos",
        "-I/usr/include/eigen3",
        str(PALABOS_SOURCE),
        "-o",
        str(binary),
        "-lplb",
        "-ltinyxml",
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError("Palabos build failed:\n" + done.stderr[-4000:])
    stamp.write_text(key)
    return binary


def json_lines(command: list[str], core: int, timeout: float) -> list[dict]:
    """Run `command` pinned to `core`; the JSON objects it prints, one a line."""
    done = subprocess.run(
        ["taskset", "-c", str(core), *command],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{done.stderr[-4000:]}")
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def spread(values: list[float]) -> dict:
    return {"min": min(values), "median": statistics.median(values), "max": max(values)}


def measure_lbmpy(options: str, repeats: int, core: int) -> dict:
    """One process per option set: code generation once, then `repeats` timed runs."""
    runs = json_lines(
        [
            sys.executable,
            str(LBMPY_SCRIPT),
            "--options",
            options,
            "--n",
            str(N),
            "--steps",
            str(LBMPY_STEPS),
            "--warmup",
            str(LBMPY_WARMUP),
            "--repeats",
            str(repeats),
        ],
        core,
        timeout=300,
    )
    first = runs[0]
    return {
        "mlups": spread([run["mlups"] for run in runs]),
        "runs_mlups": [run["mlups"] for run in runs],
        "periodic_copy_share_median": statistics.median(run["periodic_copy_share"] for run in runs),
        "settings": first["settings"],
        "codegen_seconds": first["build_seconds"],
        "steps": first["steps"],
        "warmup": first["warmup"],
        "versions": {"lbmpy": first["lbmpy"], "pystencils": first["pystencils"]},
    }


def measure_palabos(repeats: int, core: int) -> dict:
    """`repeats` processes of the compiled Palabos program."""
    binary = build_palabos()
    runs = [
        json_lines(
            [str(binary), str(N), str(PALABOS_STEPS), str(PALABOS_WARMUP)], core, timeout=120
        )[0]
        for _ in range(repeats)
    ]
    first = runs[0]
    return {
        "mlups": spread([run["mlups"] for run in runs]),
        "runs_mlups": [run["mlups"] for run in runs],
        "settings": {
            key: first[key] for key in ("lattice", "descriptor", "dynamics", "tau", "force_x")
        }
        | {
            "periodicity": "lattice.periodicity().toggleAll(true)",
            "ranks": 1,
            "build": "mpicxx -O3 -march=native -DPLB_MPI_PARALLEL, Debian's libplb",
        },
        "steps": first["steps"],
        "warmup": first["warmup"],
        "versions": {"palabos": first["version"]},
    }


def measure(
    repeats: int = 5, core: int = 1, lbmpy_options: tuple[str, ...] = LBMPY_OPTION_SETS
) -> dict:
    """MLUPS (min/median/max of `repeats`) of each peer on the fluid benchmark case; for lbmpy
    every option set, and the best (highest median) as its figure."""
    option_sets = {options: measure_lbmpy(options, repeats, core) for options in lbmpy_options}
    best = max(option_sets, key=lambda options: option_sets[options]["mlups"]["median"])
    palabos = measure_palabos(repeats, core)
    return {
        "case": {
            "lattice": "D3Q27",
            "collision": "BGK/SRT",
            "tau": 1.0,
            "forcing": "Guo",
            "force": [1e-6, 0.0, 0.0],
            "nodes": [N, N, N],
            "periodic": True,
            "precision": "double",
            "threads": 1,
        },
        "repeats": repeats,
        "core": core,
        "machine": machine(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "lbmpy": {
            "best_options": best,
            "mlups": option_sets[best]["mlups"],
            "versions": option_sets[best]["versions"],
            "option_sets": option_sets,
        },
        "palabos": palabos,
    }


def main() -> int:
    parser = argparse.ArgumentParser(
        description="MLUPS of lbmpy and Palabos on lbdem's fluid benchmark case"
    )
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--core", type=int, default=1, help="the core every run is pinned to")
    parser.add_argument(
        "--lbmpy-options",
        default=",".join(LBMPY_OPTION_SETS),
        help="comma-separated lbmpy option sets (default: all)",
    )
    args = parser.parse_args()
    result = measure(args.repeats, args.core, tuple(args.lbmpy_options.split(",")))
    out = REPO / "bench" / "results" / "peers.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
