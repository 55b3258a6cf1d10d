"""Weibull parameters that give table 1's M1 and M2 under the solver's binning.

    .venv/bin/python cases/paper/fit_weibull.py [--solver solver/build/lbdem] [--write]

Table 1 of the paper prints, beside each Weibull lambda_1, lambda_2 (2.12), the moments M1, M2,
M3 and phi_rcp of its distribution; the lambda do not give those moments (DESIGN.md 4: P2's
lambda give M1 = 1.96 um, M2 = 0.57 um^2 against the printed 1.88, 0.41). Section 3.1 compares
P2, P2,1 and P2,2 at the same M1, so the comparison the paper meant needs distributions with the
printed moments. Two parameters can match two moments: this solves for the lambda_1, lambda_2
whose binned distribution, as the solver builds it, has table 1's M1 and M2. M3 and phi_rcp then
follow and are reported, not matched.

The solver's binning (DESIGN.md 4, cases/README.md `psd.shape`): species at a_j = a_min + j
delta_a, j = 0 .. K - 1, with number fraction the Weibull probability of [(j - 1/2) delta_a,
(j + 1/2) delta_a] (the first bin from 0), normalised over the K bins; a_min = 1 um,
delta_a = 0.1 um, K = 30 (2.3). The solver then rounds counts from these fractions and reports
the moments of the counts in -check; with --write this script runs -check on each variant and
writes those moments, beside table 1's, into the variant's header
(cases/paper/3.1-psd/pN-fitted-phi030-g2.yaml).

The two equations are solved by Newton's method in (ln lambda_1, ln lambda_2) from table 1's own
lambda, with a forward-difference Jacobian (scipy is not among the project's dependencies; two
smooth equations in two unknowns need nothing more).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SOLVER = REPO / "solver" / "build" / "lbdem"
UM = 1e-6

A_MIN, STEP, K = 1.0, 0.1, 30  # um, um, species (2.3)
# phi_rcp (2.13): monodisperse 0.634, c1 = 0.0658, c2 = 0.0857
RCP_MONO, RCP_C1, RCP_C2 = 0.634, 0.0658, 0.0857


@dataclass(frozen=True)
class Printed:
    """One row of table 1: lambda_1, lambda_2 (um) and the moments printed beside them."""

    name: str
    file: str
    shape: float
    scale: float
    m1: str
    m2: str
    m3: str
    phi_rcp: str


TABLE1 = [
    Printed("P_1", "p1", 0.6, 1.0, "1.58", "0.30", "1.50", "0.672"),
    Printed("P_2", "p2", 1.0, 1.3, "1.88", "0.41", "0.92", "0.666"),
    Printed("P_3", "p3", 1.8, 2.0, "2.47", "0.48", "0.17", "0.654"),
    Printed("P_{2,1}", "p21", 1.2, 0.9, "1.89", "0.58", "0.9", "0.673"),
    Printed("P_{2,2}", "p22", 1.0, 1.7, "1.89", "0.28", "0.78", "0.658"),
]


def fractions(shape: float, scale: float) -> np.ndarray:
    """The number fraction of each of the K species, binned as the solver bins (um)."""
    edges = (np.arange(K + 1) - 0.5) * STEP
    cdf = np.where(edges > 0, -np.expm1(-((np.clip(edges, 0, None) / scale) ** shape)), 0.0)
    bins = np.diff(cdf)
    return bins / cdf[-1]


def moments(weights: np.ndarray) -> tuple[float, float, float, float]:
    """M1 (um), M2 (um^2), M3 and phi_rcp (2.13) of species weights over the K radii."""
    radius = A_MIN + STEP * np.arange(K)
    w = weights / weights.sum()
    m1 = float(w @ radius)
    d = radius - m1
    m2 = float(w @ d**2)
    m3 = float(w @ d**3) / m2**1.5
    return m1, m2, m3, RCP_MONO + RCP_C1 * math.sqrt(m2) / m1 + RCP_C2 * m2 * m3 / m1**2


def fit(
    m1: float, m2: float, shape: float, scale: float, tol: float = 1e-12
) -> tuple[float, float]:
    """lambda_1, lambda_2 (um) whose binned M1, M2 are m1, m2: Newton's method in logs."""

    def residual(x: np.ndarray) -> np.ndarray:
        got = moments(fractions(*np.exp(x)))
        return np.array([got[0] / m1 - 1.0, got[1] / m2 - 1.0])

    x = np.log([shape, scale])
    for _ in range(100):
        r = residual(x)
        if np.max(np.abs(r)) < tol:
            return float(np.exp(x[0])), float(np.exp(x[1]))
        h = 1e-7
        jac = np.column_stack([(residual(x + h * e) - r) / h for e in np.eye(2)])
        dx = np.linalg.solve(jac, -r)
        x = x + dx * min(1.0, 0.5 / np.max(np.abs(dx)))  # at most a factor e^0.5 per step
    raise RuntimeError(f"no Weibull with M1 = {m1}, M2 = {m2} under this binning")


def check_moments(case: Path, shape: float, scale: float, solver: Path) -> dict[str, float]:
    """-check's moments of a case run with these Weibull parameters (its count-based moments)."""
    proc = subprocess.run(
        [str(solver), str(case), "-check", "-particles_psd_shape", repr(shape),
         "-particles_psd_scale", repr(scale * UM)],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"},
        check=False,
    )  # fmt: skip
    line = next((s for s in proc.stdout.splitlines() if s.startswith("{")), None)
    if line is None or not json.loads(line)["ok"]:
        raise RuntimeError(
            f"{case}: -check refuses lambda = {shape}, {scale}: {proc.stdout}{proc.stderr}"
        )
    sp = json.loads(line)["species"]
    return {"M1": sp["M1"] / UM, "M2": sp["M2"] / UM**2, "M3": sp["M3"], "phi_rcp": sp["phi_rcp"]}


HEADER = (
    "The paper's {label} with table 1's M1 and M2: a variant of {printed}.",
    "Section 3.1, figures 8-13: phi = 0.3, G = 2 MPa/m as in {printed}; only the lambda differ."
    " Table 1 prints for {label}: lambda_1 = {shape:g}, lambda_2 = {scale:g} um; M1, M2, M3,"
    " phi_rcp = {m1} um, {m2} um^2, {m3}, {rcp}. Those lambda give other moments ({printed}'s"
    " -check: {p_m1:.3f} um, {p_m2:.3f} um^2, {p_m3:.3f}, {p_rcp:.4f}). Section 3.1 compares"
    " distributions at fixed M1 (P_2, P_{{2,1}}, P_{{2,2}}: 1.88, 1.89, 1.89 um), so this file runs"
    " the Weibull (2.12) on the same a_min = 1 um, a_max = 3.9 um, delta_a = 0.1 um (K = 30)"
    " whose binned M1 and M2 are table 1's: lambda_1 = {f_shape:.6f}, lambda_2 = {f_scale:.6f} um"
    " (cases/paper/fit_weibull.py).",
    "Its -check moments: M1 = {v_m1:.4f} um, M2 = {v_m2:.4f} um^2 (table 1: {m1}, {m2});"
    " M3 = {v_m3:.3f}, phi_rcp = {v_rcp:.4f} (table 1: {m3}, {rcp}): two parameters match two"
    " moments, M3 and phi_rcp follow.",
    "The fitted lambda lie near table 1's pair exchanged: lambda_1 = {scale:g},"
    " lambda_2 = {shape:g} um give, binned so, M1, M2, M3, phi_rcp = {s_m1:.3f}, {s_m2:.3f},"
    " {s_m3:.3f}, {s_rcp:.4f}; this suggests, and does not show, that table 1 prints its two"
    " lambda columns swapped.",
    "tests/solver/test_paper_cases.py holds -check's M1 and M2 to table 1's within 0.5%.",
)


def comment(paragraphs: list[str]) -> str:
    """YAML comment lines of at most 100 characters, one paragraph after another; a number is
    not parted from its unit, nor from the "=" before it."""
    wrap = textwrap.TextWrapper(width=100, initial_indent="# ", subsequent_indent="# ")
    glue = [(" um", "\xa0um"), (" = ", "\xa0=\xa0")]
    out = []
    for p in paragraphs:
        for a, b in glue:
            p = p.replace(a, b)
        out.append(wrap.fill(p).replace("\xa0", " ") + "\n")
    return "".join(out)


def write_variant(row: Printed, solver: Path) -> Path:
    """pN-fitted-phi030-g2.yaml beside the printed case: its body, the fitted lambda, a header."""
    printed_path = HERE / "3.1-psd" / f"{row.file}-phi030-g2.yaml"
    text = printed_path.read_text()
    body = text[text.index("\n# Not in the paper") + 1 :]
    f_shape, f_scale = fit(float(row.m1), float(row.m2), row.shape, row.scale)
    got = check_moments(printed_path, f_shape, f_scale, solver)
    own = check_moments(printed_path, row.shape, row.scale, solver)
    swapped = moments(fractions(row.scale, row.shape))
    stem = f"{row.file}-fitted-phi030-g2"
    body = re.sub(r"(?m)^name: .*$", f"name: paper-{stem}", body)
    body = re.sub(r"(?m)^    shape: .*$", f"    shape: {f_shape:.6f}", body)
    body = re.sub(r"(?m)^    scale: .*$", f"    scale: {f_scale:.6f}e-6", body)
    body = re.sub(r"# (P_\S+) of table 1", r"# \1 fitted to table 1's M1, M2", body)
    body = body.replace(f"paper-{row.file}-phi030-g2.h5", f"paper-{stem}.h5")
    fields = {
        "label": row.name, "printed": printed_path.name, "shape": row.shape, "scale": row.scale,
        "m1": row.m1, "m2": row.m2, "m3": row.m3, "rcp": row.phi_rcp,
        "p_m1": own["M1"], "p_m2": own["M2"], "p_m3": own["M3"], "p_rcp": own["phi_rcp"],
        "f_shape": f_shape, "f_scale": f_scale,
        "v_m1": got["M1"], "v_m2": got["M2"], "v_m3": got["M3"], "v_rcp": got["phi_rcp"],
        "s_m1": swapped[0], "s_m2": swapped[1], "s_m3": swapped[2], "s_rcp": swapped[3],
    }  # fmt: skip
    out = HERE / "3.1-psd" / f"{stem}.yaml"
    out.write_text(comment([p.format(**fields) for p in HEADER]) + body)
    return out


def four(m: tuple[float, float, float, float]) -> str:
    return f"{m[0]:.3f}, {m[1]:.3f}, {m[2]:.3f}, {m[3]:.4f}"


def table() -> str:
    """Each row of table 1: its lambda's binned moments, the fit, and the lambda exchanged."""
    lines = [
        "| PSD | table 1 lambda_1, lambda_2 | their M1, M2, M3, phi_rcp | table 1 M1, M2, M3,"
        " phi_rcp | fitted lambda_1, lambda_2 | fitted M1, M2, M3, phi_rcp | the lambda exchanged:"
        " M1, M2, M3, phi_rcp |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in TABLE1:
        f_shape, f_scale = fit(float(row.m1), float(row.m2), row.shape, row.scale)
        lines.append(
            f"| {row.name} | {row.shape:g}, {row.scale:g}"
            f" | {four(moments(fractions(row.shape, row.scale)))}"
            f" | {row.m1}, {row.m2}, {row.m3}, {row.phi_rcp} | {f_shape:.4f}, {f_scale:.4f}"
            f" | {four(moments(fractions(f_shape, f_scale)))}"
            f" | {four(moments(fractions(row.scale, row.shape)))} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--solver", type=Path, default=SOLVER)
    ap.add_argument("--write", action="store_true", help="write the variant case files")
    a = ap.parse_args(argv)
    sys.stdout.write(table())
    for row in TABLE1 if a.write else ():
        sys.stdout.write(f"wrote {write_variant(row, a.solver).relative_to(REPO)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
