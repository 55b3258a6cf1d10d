"""`make regress`: run each case of cases/regression and compare its result with the reference
in cases/regression/reference/ by `lbdem compare` at the tolerance tolerances.yaml states.

    .venv/bin/python cases/regression/regress.py           # run and compare; exit 1 on a difference
    .venv/bin/python cases/regression/regress.py --update  # rewrite the references (a meant change)

A reference changes only with a change of the physics or the numerics that is meant, and the
commit that rewrites it says why.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
LBDEM = Path(sys.executable).parent / "lbdem"
ENV = {
    **os.environ,
    "OMPI_ALLOW_RUN_AS_ROOT": "1",
    "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
    "OMPI_MCA_rmaps_base_oversubscribe": "1",
}


def manifest() -> tuple[dict[str, dict[str, float]], list[str]]:
    spec = yaml.safe_load((HERE / "tolerances.yaml").read_text())
    skip = [str(s) for s in spec.pop("skip", [])]
    return spec, skip


def run(name: str, ranks: int, folder: Path, case: Path | None = None) -> tuple[Path, float]:
    """Run one case (or another file in its place) in folder; returns its result and wall time."""
    result = folder / f"{name}.h5"
    case = case or HERE / f"{name}.yaml"
    start = time.perf_counter()
    proc = subprocess.run(
        ["mpirun", "-n", str(ranks), str(SOLVER), str(case), "-output", str(result)],
        cwd=folder,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{name}: lbdem exited {proc.returncode}: {proc.stderr[-2000:]}")
    return result, time.perf_counter() - start


def compare(
    name: str, result: Path, rtol: float, skip: list[str]
) -> subprocess.CompletedProcess[str]:
    """`lbdem compare` of a result with its reference."""
    cmd = [str(LBDEM), "compare", str(result), str(HERE / "reference" / f"{name}.h5")]
    cmd += ["--rtol", repr(rtol), "--scaled", *(a for s in skip for a in ("--skip", s))]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--update", action="store_true", help="rewrite the references")
    parser.add_argument("cases", nargs="*", help="names of cases (default: all)")
    args = parser.parse_args()
    spec, skip = manifest()
    names = args.cases or sorted(spec)
    failed = 0
    with tempfile.TemporaryDirectory(prefix="lbdem-regress-") as tmp:
        for name in names:
            ranks, rtol = int(spec[name]["ranks"]), float(spec[name]["rtol"])
            result, wall = run(name, ranks, Path(tmp))
            if args.update:
                shutil.copyfile(result, HERE / "reference" / f"{name}.h5")
                print(f"{name:12} {wall:6.2f} s  reference written")
                continue
            out = compare(name, result, rtol, skip)
            ok = out.returncode == 0
            failed += not ok
            print(
                f"{name:12} {wall:6.2f} s  {ranks} ranks  rtol {rtol:g}  "
                f"{'agrees' if ok else 'DIFFERS'}"
            )
            if not ok:
                print(out.stdout + out.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
