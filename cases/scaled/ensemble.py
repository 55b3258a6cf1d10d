"""Average the size segregation of several runs of one bidisperse case (packing seeds).

One run of a small box holds a few dozen particles, and a few large ones decide its C_Sigma
(cases/scaled/README.md). This reads the result files of runs that differ only in
particles.seed, puts their series on one L/W grid, and reports across the runs the mean and the
standard error of

  S = 2 (C_small - C_large), the signed form of C_Sigma (the paper's (3.3) with K = 2 species is
      2 |C_1 - C_2|): positive when the large particles sit nearer the centre than the small;
  C_Sigma, C and the C_j as the solver wrote them,

in an early window (L/W 0 to 5) and a late one (the last 10 L/W every run reached), with the
late-minus-early change and its standard error. It writes summary.json, a Markdown table
(summary.md) and a plot of S (ensemble-segregation.png) into the output folder.

    python cases/scaled/ensemble.py OUT_DIR RESULT.h5 [RESULT.h5 ...]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from lbdem.results import read_series, read_species

EARLY = (0.0, 5.0)  # L/W window of the start
LATE_SPAN = 10.0  # L/W: the late window is the last LATE_SPAN every run reached
GRID = 0.25  # L/W spacing of the common grid


def read_run(path: Path) -> dict[str, np.ndarray]:
    """The series of one bidisperse result file, species ordered small then large."""
    species = read_species(path)
    radius = np.asarray(species["radius"]) if species else np.zeros(0)
    if radius.size != 2:
        raise ValueError(
            f"{path}: species/radius has {radius.size} species; "
            "the ensemble needs a bidisperse run (2)"
        )
    s, _ = read_series(path, ["L_over_W", "C", "C_sigma", "C_j"])
    C_j = s["C_j"][:, np.argsort(radius)]
    return {
        "L_over_W": s["L_over_W"],
        "C": s["C"],
        "C_sigma": s["C_sigma"],
        "C_small": C_j[:, 0],
        "C_large": C_j[:, 1],
        "S": 2.0 * (C_j[:, 0] - C_j[:, 1]),
    }


def window_means(run: dict[str, np.ndarray], lo: float, hi: float) -> dict[str, float]:
    """Each quantity's mean over the rows with lo <= L/W <= hi."""
    x = run["L_over_W"]
    keep = (x >= lo) & (x <= hi)
    if not np.any(keep):
        raise ValueError(f"no rows with {lo} <= L/W <= {hi}")
    return {k: float(np.mean(v[keep])) for k, v in run.items() if k != "L_over_W"}


def mean_and_error(values: list[float]) -> tuple[float, float]:
    """The mean and its standard error (sample standard deviation / sqrt(n); nan for one run)."""
    v = np.asarray(values, dtype=float)
    se = float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan
    return float(np.mean(v)), se


def summarise(runs: list[dict[str, np.ndarray]]) -> dict:
    reach = min(float(r["L_over_W"][-1]) for r in runs)
    late = (max(reach - LATE_SPAN, EARLY[1]), reach)
    early_w = [window_means(r, *EARLY) for r in runs]
    late_w = [window_means(r, *late) for r in runs]
    out: dict = {"runs": len(runs), "early_window": list(EARLY), "late_window": list(late)}
    out["quantities"] = {}
    for k in early_w[0]:
        e = [w[k] for w in early_w]
        lt = [w[k] for w in late_w]
        change = [b - a for a, b in zip(e, lt, strict=True)]
        out["quantities"][k] = {
            "early": mean_and_error(e),
            "late": mean_and_error(lt),
            "change": mean_and_error(change),
            "per_run_early": e,
            "per_run_late": lt,
        }
    return out


def markdown(summary: dict, names: list[str]) -> str:
    lo, hi = summary["late_window"]
    lines = [
        f"{summary['runs']} runs ({', '.join(names)}); early L/W {EARLY[0]:g} to {EARLY[1]:g}, "
        f"late L/W {lo:.1f} to {hi:.1f}.",
        "Mean over the runs +- its standard error.",
        "",
        "| quantity | early | late | late - early |",
        "|---|---|---|---|",
    ]
    for k, q in summary["quantities"].items():
        cells = [f"{m:+.4f} +- {se:.4f}" for m, se in (q["early"], q["late"], q["change"])]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(runs: list[dict[str, np.ndarray]], names: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reach = min(float(r["L_over_W"][-1]) for r in runs)
    x = np.arange(0.0, reach + 1e-12, GRID)
    S = np.array([np.interp(x, r["L_over_W"], r["S"]) for r in runs])
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, r in zip(names, runs, strict=True):
        ax.plot(r["L_over_W"], r["S"], lw=0.8, alpha=0.6, label=name)
    mean = S.mean(axis=0)
    ax.plot(x, mean, "k", lw=2, label=f"mean of {len(runs)}")
    if len(runs) > 1:
        se = S.std(axis=0, ddof=1) / math.sqrt(len(runs))
        ax.fill_between(x, mean - se, mean + se, color="k", alpha=0.15, label="+- standard error")
    ax.axhline(0.0, color="grey", lw=0.5)
    ax.set_xlabel("L / W")
    ax.set_ylabel("S = 2 (C_small - C_large)")
    title = "Size segregation over packing seeds (S > 0: large nearer the centre)"
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_names(paths: list[Path]) -> list[str]:
    """Short labels: the file names if they differ, else their folders', else the runs' numbers."""
    for label in (lambda p: p.stem, lambda p: p.parent.name):
        names = [label(p) for p in paths]
        if len(set(names)) == len(names):
            return names
    return [f"run {i + 1}" for i in range(len(paths))]


def main(argv: list[str] | None = None) -> int:
    fmt = argparse.RawDescriptionHelpFormatter
    p = argparse.ArgumentParser(description=__doc__, formatter_class=fmt)
    p.add_argument("out", type=Path)
    p.add_argument("results", type=Path, nargs="+")
    a = p.parse_args(argv)
    runs = [read_run(r) for r in a.results]
    names = run_names(a.results)
    summary = summarise(runs)
    summary["files"] = [str(r) for r in a.results]
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "summary.json").write_text(json.dumps(summary, indent=1))
    table = markdown(summary, names)
    (a.out / "summary.md").write_text(table)
    plot(runs, names, a.out / "ensemble-segregation.png")
    print(table, end="")  # noqa: T201
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
