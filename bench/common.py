"""What the benchmarks share: the solver, its MPI environment, and one run read back for its
timing (the result's /timing attributes, solver/src/run.c)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import h5py
import yaml

REPO = Path(__file__).resolve().parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
ENV = {
    **os.environ,
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
}


def timed_run(
    case: dict,
    ranks: int,
    workdir: Path,
    *args: str,
    output: str | None = None,
    solver: Path = SOLVER,
    bind: bool = True,
) -> tuple[dict[str, float], Path]:
    """Run case on ranks (bound to cores unless bind is False: an oversubscribed grid) and return
    the numeric /timing attributes of its result, and the result's path."""
    stem = output or f"{case['name']}-{ranks}"
    path = workdir / f"{stem}.yaml"
    path.write_text(yaml.safe_dump(case))
    result = workdir / f"{stem}.h5"
    binding = ["--bind-to", "core"] if bind else []
    cmd = ["mpirun", *binding, "-n", str(ranks), str(solver), str(path), "-output", str(result)]
    subprocess.run([*cmd, *args], cwd=workdir, env=ENV, capture_output=True, check=True)
    with h5py.File(result, "r") as f:
        attrs = f["timing"].attrs.items()
        timing = {k: float(v) for k, v in attrs if not isinstance(v, str | bytes)}
    return timing, result
