"""Suspension viscosity (issue 22, item 1, reduced): the channel's eta_s = G W^2 / (12 <u>) (the
paper's section 2.4, figure 20) of monodisperse suspensions between rough walls, against
Einstein-Batchelor (1 + 2.5 phi + 6.2 phi^2) and Krieger-Dougherty (1 - phi/phi_rcp)^(-2.5 phi_rcp)
with phi_rcp = 0.634 of monodisperse spheres ((2.13) with M2 = M3 = 0).

    .venv/bin/python cases/verification/viscosity.py          # the ladder: docs/verification/
    .venv/bin/python cases/verification/viscosity.py --report # rewrite the report from the cache

Pinned: a = 4 dx (dx = 0.4 um), `hydrodynamic_radius: fitted` (an option; contact is the default),
tau = 1.5 (the fitted radius's range ends there; it halves the steps per viscous time W^2/nu
against tau = 1, which the 2-core budget needs), rough walls of a_w = a, X = Z = 8 a,
G = 1e5 Pa/m (Re_c = 0.14 in clear fluid at W/a = 16, Re_p = rho gamma_wall a^2 / mu = 3e-3: Stokes
flow, and migration, whose time is about (W/a)^2 strains, is thousands of viscous times away).
Every run starts at rest with a fresh packing (seeds 1, 2, 3) and runs to t nu / W^2 = T_END.
The window: T0 <= t nu / W^2 <= T_END. The start-up of a Newtonian fluid of viscosity eta between
walls leaves <u>(t) / <u>(inf) = 1 - D(eta t nu / (mu W^2)), D(s) = sum over odd n of
96 / (n pi)^4 exp(-(n pi)^2 s); `corrected` undoes it row by row (the suspension taken as such a
fluid, of the fluid's density: neutrally buoyant); `raw` is the plain mean of the series.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from pathlib import Path
from threading import Lock
from typing import Any

import h5py
import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import verify  # noqa: E402

OUT = verify.REPO / "out" / "viscosity"
DOCS = verify.REPO / "docs" / "verification"
DX, RHO, NU, MU = verify.DX, verify.RHO, verify.NU, verify.MU
A_DX = 4
A = A_DX * DX
TAU = 1.5
G = 1.0e5  # Pa/m
BOX_A = 8  # X = Z = 8 a
PHI_RCP = 0.634  # (2.13), monodisperse
T0, T_END = 0.3, 0.55  # window in t nu / W^2
SEEDS = (1, 2, 3)
LOCK = Lock()
# (phi, W/a): phi = 0 is the clear channel between the same rough walls (the walls' own share)
LADDER = [(phi, 16) for phi in (0.0, 0.05, 0.1, 0.2, 0.3, 0.4)] + [(0.0, 24), (0.3, 24)]


TEMPLATE = """# The channel's eta_s against Einstein-Batchelor and Krieger-Dougherty

Issue 22, item 1, reduced to what two shared cores run in about 40 CPU minutes
(`cases/verification/viscosity.py`, `make viscosity`). {date}, {machine}, one rank per run.

{table}

![eta_s against phi](viscosity.png)

- Pinned: a = 4 dx = 1.6 um, `hydrodynamic_radius: fitted`, tau = 1.5, rough walls of a_w = a,
  X = Z = 8 a, G = 1e5 Pa/m (Stokes flow: Re_c = 0.14 clear at W/a = 16), packing seeds 1-3.
- eta_s/mu is the mean of the series' G W^2 / (12 <u>) / mu over t nu / W^2 = 0.3 to 0.55;
  `corrected` undoes, row by row, the start-up deficit of a Newtonian fluid of that viscosity
  (it matters for the clear channel, 0.924 raw against 0.900; not at phi 0.3, where the
  suspension's own viscosity has developed it by t nu / W^2 = 0.2). The standard error is over
  the seeds. The trend is the corrected series' change over the window: a steady eta_s has 0.
- The clear channel (one sphere on the mid-plane, where the shear is zero: rough walls need
  particles) reads 0.900 at W/a = 16 and 0.932 at 24: the walls' no-slip planes lie beyond W,
  (1/0.900)^(1/3) - 1 = 3.6% of 16 a and 2.4% of 24 a, the same 0.57 a in both, about 0.29 a
  behind each wall's inner edge. `over clear channel` divides it out: the particles' share.
- C did not move: its largest drift over the window is below 2e-4 against a seed scatter of C(0)
  of 5e-3 to 2e-2 (column C(0) seed sd), as Re_p = 3e-3 and a strain below 1 leave migration
  far off.
- Every packing is steady (its trend within 1.1% over the window) since solver 0.9.0: at a node
  two solids reach, each counts its coverage by its own radius (solver/PSM.md "Shells at shared
  nodes"). Before it, the fitted radius's shells filled the gap of close pairs and three of six
  packings at phi 0.3 kept rising with C fixed (W/a 24, seed 1: 3.6 to 12).
- Against theory, over the clear channel: phi 0.05 +3.5% (Einstein-Batchelor; seed 3 alone
  +9%), phi 0.1 +0.2%, phi 0.2 -3% (Krieger-Dougherty), phi 0.3 -15% at W/a 16 and -9% at
  W/a 24, phi 0.4 -27%. The deficit grows with phi and, at phi 0.3, falls with W/a: the two
  widths fit 1 - 2.6 a / W (16% at W/a 16), which extrapolates to a bulk of 2.81, +2% from
  Krieger-Dougherty; the two widths' difference is 1.6 of its standard errors, so the 2.6 a
  holds to about half. cases/README.md says what W/a a user needs.
- The particles do not turn: the ladder, like the paper, transmits no torque
  (`particles.hydrodynamic_torque` false), while Einstein-Batchelor and Krieger-Dougherty are
  for free, torque-free spheres, and a sphere held from turning takes more of a shear's stress.
  With the torque (2026-12-21, this host, the same packings at W/a 16 and X = Z = 8 a, seeds
  1-3; not in the table): phi 0.1 1.240 ± 0.010 over the clear channel (-5.5% from
  Einstein-Batchelor; -5.7% from the ladder's 1.315), phi 0.3 2.111 ± 0.041 (-10% from the
  ladder's 2.348; -24% from Krieger-Dougherty, -8.5% from its value less the walls' 16%).
- Cut for the budget (two shared cores): one width at phi other than 0.3, no W/a = 26 (the
  paper's W/a_max), no P2 (bidisperse) row, and the bulk reference without walls (a decaying
  shear wave with particles) was not run.
"""


def einstein_batchelor(phi: float) -> float:
    return 1.0 + 2.5 * phi + 6.2 * phi * phi


def krieger_dougherty(phi: float, rcp: float = PHI_RCP) -> float:
    return (1.0 - phi / rcp) ** (-2.5 * rcp)


def startup_deficit(s: np.ndarray) -> np.ndarray:
    """D(s): the mean velocity still missing at s = nu_eff t / W^2 after a start from rest."""
    d = np.zeros_like(s)
    for n in range(1, 40, 2):
        d += 96.0 / (n * math.pi) ** 4 * np.exp(-((n * math.pi) ** 2) * s)
    return d


def corrected(eta_r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """eta_inf of each row, eta_r = eta_inf / (1 - D(eta_inf s)), by fixed point
    (s = t nu / W^2)."""
    e = eta_r.copy()
    for _ in range(60):
        e = eta_r * (1.0 - startup_deficit(e * s))
    return e


def case(phi: float, w_a: int, seed: int, t_end: float = T_END, box_a: int = BOX_A) -> dict:
    W, X = w_a * A, box_a * A
    t_visc = W * W / NU
    dt = DX * DX * (TAU - 0.5) / (3.0 * NU)  # (2.4)
    rows = max(int(0.01 * t_visc / dt), 1)  # a row every 0.01 W^2 / nu
    c: dict[str, Any] = {
        "name": f"viscosity-phi{phi:g}-w{w_a}-s{seed}",
        "domain": {"length": X, "width": W, "depth": X},
        "lattice": {"dx": DX, "tau": TAU},
        "fluid": {"density": RHO, "viscosity": NU, "pressure_gradient": G},
        "walls": {"type": "rough"},
        "run": {"time": t_end * t_visc},
        "output": {"series_interval": rows, "profile_interval": 10**9, "profile_bins": w_a},
    }
    if phi > 0:
        c["particles"] = {
            "hydrodynamic_radius": "fitted",
            "volume_fraction": phi,
            "density": RHO,
            "psd": {"type": "monodisperse", "radius": A},
            "contact": dict(verify.CONTACT),
            "seed": seed,
        }
        c["dem"] = {"substeps": "auto"}
    else:  # rough walls need particles: one sphere on the mid-plane, where the shear is zero
        c["particles"] = {
            "hydrodynamic_radius": "fitted",
            "positions": [X / 2, W / 2, X / 2, A],
            "density": RHO,
            "contact": dict(verify.CONTACT),
        }
        c["dem"] = {"substeps": "auto"}
    return c


def solve(c: dict, folder: Path, args: tuple[str, ...] = ()) -> dict[str, Any]:
    """One rank; the series' t nu / W^2, eta_s / mu and C, and the run's seconds."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "case.yaml").write_text(yaml.safe_dump(c, sort_keys=False))
    result = folder / "result.h5"
    proc = subprocess.run(
        [str(verify.SOLVER), "case.yaml", "-output", str(result), *args],
        cwd=folder, env=verify.ENV, capture_output=True, text=True, timeout=3600, check=False,
    )  # fmt: skip
    if proc.returncode != 0:
        raise RuntimeError(f"{folder}: lbdem exited {proc.returncode}: {proc.stderr[-2000:]}")
    return read(c, result)


def completed(result: Path) -> bool:
    """A result file of a run that ended by its own rule (a run killed with its driver is not)."""
    try:
        with h5py.File(result, "r", swmr=True) as f:
            return f.attrs["status"] == "completed"
    except OSError:
        return False


def read(c: dict, result: Path) -> dict[str, Any]:
    W = c["domain"]["width"]
    with h5py.File(result, "r") as f:
        s = f["series"]
        keep = s["step"][...] > 0
        out = {
            "s": (s["time"][...][keep] * NU / (W * W)).tolist(),
            "eta_r": (s["eta_s"][...][keep] / MU).tolist(),
            "C": s["C"][...][keep].tolist() if "C" in s else [],
            "C0": float(s["C"][0]) if "C" in s else None,
            "phi_built": float(f["species"].attrs["volume_fraction"]) if "species" in f else 0.0,
            "wall_time": float(f["timing"].attrs["total"]),
            "steps": int(s["step"][-1]),
        }
    return out


def window(run: dict[str, Any], t0: float = T0, t1: float = T_END) -> dict[str, float]:
    s, e = np.array(run["s"]), np.array(run["eta_r"])
    w = (s >= t0 - 1e-9) & (s <= t1 + 1e-9)
    ec = corrected(e[w], s[w])
    out = {"raw": float(e[w].mean()), "corrected": float(ec.mean())}
    # the corrected series' change over the window, relative: 0 for a developed, steady flow
    out["trend"] = float((ec[-1] - ec[0]) / ec.mean())
    if run["C"]:
        c = np.array(run["C"])
        out["C_drift"] = float(c[w][-1] - run["C0"])
    return out


def run_ladder(jobs: int, only: list[str] | None = None) -> dict[str, Any]:
    OUT.mkdir(parents=True, exist_ok=True)
    cache = OUT / "runs.json"
    runs = json.loads(cache.read_text()) if cache.exists() else {}
    tasks = [(phi, w, seed) for phi, w in LADDER for seed in (SEEDS if phi > 0 else (1,))]
    if only:
        tasks = [t for t in tasks if f"{t[0]:g}/{t[1]}/{t[2]}" in only]
    tasks.sort(
        key=lambda t: (t[0] >= 0.4, -(t[1] ** 5) * (1 + 3 * t[0]))
    )  # dearest first, 0.4 last

    def one(t: tuple[float, int, int]) -> None:
        key = f"{t[0]:g}/{t[1]}/{t[2]}"
        if key in runs:
            return
        folder = OUT / "runs" / key.replace("/", "-")
        done = folder / "result.h5"
        r = read(case(*t), done) if completed(done) else solve(case(*t), folder)
        with LOCK:
            runs[key] = r
            cache.write_text(json.dumps(runs))
        line = f"viscosity: {key}: eta_r {window(r)}, {r['wall_time']:.0f} s"
        print(line, flush=True)  # noqa: T201

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(one, tasks))
    return runs


def table(runs: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for phi, w in LADDER:
        keys = [k for k in runs if k.startswith(f"{phi:g}/{w}/")]
        if not keys:
            continue
        ws = [window(runs[k]) for k in keys]
        n = len(ws)
        row: dict[str, Any] = {"phi": phi, "W_over_a": w, "seeds": n}
        for kind in ("raw", "corrected"):
            v = np.array([x[kind] for x in ws])
            row[kind] = float(v.mean())
            row[kind + "_se"] = float(v.std(ddof=1) / math.sqrt(n)) if n > 1 else 0.0
        if phi > 0:
            c0 = np.array([runs[k]["C0"] for k in keys])
            row["C0_sd"] = float(c0.std(ddof=1)) if n > 1 else 0.0
            row["C_drift_max"] = float(max(abs(x["C_drift"]) for x in ws))
            row["per_seed"] = ", ".join(
                f"{x['corrected']:.2f} ({100 * x['trend']:+.0f}%)" for x in ws
            )
            row["phi_built"] = float(np.mean([runs[k]["phi_built"] for k in keys]))
        row["einstein_batchelor"] = einstein_batchelor(phi)
        row["krieger_dougherty"] = krieger_dougherty(phi)
        row["wall_time"] = float(sum(runs[k]["wall_time"] for k in keys))
        rows.append(row)
    clear = {r["W_over_a"]: r["corrected"] for r in rows if r["phi"] == 0}
    for r in rows:  # the particles' share: over the clear channel's between the same walls
        c = clear.get(r["W_over_a"])
        r["over_clear"] = r["corrected"] / c if c else float("nan")
        r["over_clear_se"] = r["corrected_se"] / c if c else float("nan")
    return rows


def markdown(rows: list[dict[str, Any]], meta: dict[str, str]) -> str:
    head = (
        "| phi | W/a | seeds | eta_s/mu raw | corrected | over clear channel | Einstein-Batchelor "
        "| Krieger-Dougherty | C drift (max) | C(0) seed sd "
        "| each seed (trend over the window) | CPU s |\n"
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|\n"
    )
    lines = []
    for r in rows:
        drift = f"{r['C_drift_max']:.4f}" if "C_drift_max" in r else ""
        sd = f"{r['C0_sd']:.4f}" if "C0_sd" in r else ""
        lines.append(
            f"| {r['phi']:g} | {r['W_over_a']} | {r['seeds']} "
            f"| {r['raw']:.3f} ± {r['raw_se']:.3f} "
            f"| {r['corrected']:.3f} ± {r['corrected_se']:.3f} "
            f"| {r['over_clear']:.3f} ± {r['over_clear_se']:.3f} "
            f"| {r['einstein_batchelor']:.3f} | {r['krieger_dougherty']:.3f} | {drift} | {sd} "
            f"| {r.get('per_seed', '')} | {r['wall_time']:.0f} |"
        )
    return TEMPLATE.format(
        date=meta["date"], machine=meta["machine"], table=head + "\n".join(lines)
    )


def report(runs: dict[str, Any]) -> None:
    rows = table(runs)
    DOCS.mkdir(parents=True, exist_ok=True)
    meta = {"date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"), "machine": verify.machine()}
    (DOCS / "viscosity.md").write_text(markdown(rows, meta))
    (DOCS / "viscosity.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    with (DOCS / "viscosity.csv").open("w", newline="") as f:
        wr = csv.DictWriter(
            f,
            fieldnames=list(dict.fromkeys(k for r in rows for k in r)),  # every row's keys, once
            extrasaction="ignore",
        )
        wr.writeheader()
        for r in rows:
            wr.writerow(r)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4))
    p = np.linspace(0, 0.45, 200)
    ax.plot(p, krieger_dougherty(p), "k-", label=f"Krieger-Dougherty, $\\phi_{{rcp}}$ = {PHI_RCP}")
    ax.plot(p[p <= 0.2], einstein_batchelor(p[p <= 0.2]), "k--", label="Einstein-Batchelor")
    for w, mk in ((16, "o"), (24, "s")):
        rr = [r for r in rows if r["W_over_a"] == w]
        ax.errorbar([r["phi"] for r in rr], [r["over_clear"] for r in rr],
                    yerr=[r["over_clear_se"] for r in rr], fmt=mk, capsize=3,
                    label=f"lbdem, channel $\\eta_s$ over clear, W/a = {w}")  # fmt: skip
    ax.set_xlabel(r"$\bar\phi$")
    ax.set_ylabel(r"$\bar\eta_s / \eta_f$ (particles' share: over the clear channel's)")
    ax.legend(fontsize=7)
    ax.set_title(f"a = {A_DX} dx, tau {TAU}, fitted radius, rough walls", fontsize=9)
    fig.tight_layout()
    fig.savefig(DOCS / "viscosity.png", dpi=120)
    fig, ax = plt.subplots(figsize=(6.5, 4))  # every run's series: the window's stationarity
    colours = {0.0: "k", 0.05: "C0", 0.1: "C1", 0.2: "C2", 0.3: "C3", 0.4: "C4"}
    for key, r in sorted(runs.items()):
        phi, w, _ = key.split("/")
        ax.plot(
            r["s"],
            r["eta_r"],
            "-" if w == "16" else "--",
            color=colours.get(float(phi), "C5"),
            lw=1,
        )
    ax.axvspan(T0, T_END, color="0.9")
    ax.set_ylim(0, 6)
    ax.set_xlabel(r"$t \nu / W^2$")
    ax.set_ylabel(r"$\eta_s / \eta_f$ (series)")
    ax.set_title(
        "every run: solid W/a = 16, dashed 24; colour by phi (black: clear); grey: window",
        fontsize=8,
    )
    fig.tight_layout()
    fig.savefig(DOCS / "viscosity_series.png", dpi=120)
    print(json.dumps(rows, indent=1))  # noqa: T201


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--only", nargs="*", help="runs to do, phi/W_over_a/seed (default: all)")
    parser.add_argument(
        "--report", action="store_true", help="only rewrite the report from the cache"
    )
    a = parser.parse_args()
    if a.report:
        runs = json.loads((OUT / "runs.json").read_text())
    else:
        runs = run_ladder(a.jobs, a.only)
    report(runs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
