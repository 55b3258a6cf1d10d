"""The PSM row kernel collides a covered row in one pass, (2.9) at every node, with B = 0 and no
solids where none covers (kernels.c): such a node must get the plain kernel's bits, so that where
solids fall along a row changes nothing elsewhere in it. solver/test/kernel_check.c collides one
row of 50 nodes with random populations (densities off 1, so that 1 / rho is not exact) both
ways, forced and not, 8 of its nodes covered with random B and one or two solids; perturbed so
that the PSM loop divides by rho where the plain one multiplies by 1 / rho, it finds 65 of the
populations differ."""

from __future__ import annotations

import json
import subprocess

from conftest import REPO

CHECK = REPO / "solver" / "build" / "kernel_check"


def test_nodes_no_solid_covers_get_the_plain_kernels_bits():
    proc = subprocess.run([str(CHECK)], capture_output=True, text=True, timeout=60, check=False)
    out = json.loads(proc.stdout)
    # 2 variants x (42 uncovered nodes x 27 populations + the 2 x 27 x ghosts)
    assert out["compared"] == 2 * (42 * 27 + 2 * 27), out
    assert out["differ"] == 0 and proc.returncode == 0, out
