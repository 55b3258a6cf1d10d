"""The paper's figures as functions of a result file (basic set: C against L/W, the velocity
profile, any series against L/W), rendered off-screen to PNG bytes."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

from matplotlib.figure import Figure  # noqa: E402

from .results import read_profiles, read_series  # noqa: E402


class PlotUnavailable(LookupError):
    """The result holds no data for this plot (yet)."""


def series_figure(path: str | Path, name: str, x: str = "L_over_W") -> Figure:
    """One series against L/W (or another series)."""
    series, units = read_series(path, [name, x])
    if name not in series or x not in series:
        raise PlotUnavailable(f"the result has no series {name!r} against {x!r}")
    if len(series[name]) == 0:
        raise PlotUnavailable(f"the series {name!r} has no rows yet")
    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.add_subplot()
    values = series[name]
    if values.ndim == 2:
        for j in range(values.shape[1]):
            ax.plot(series[x], values[:, j], label=f"{name}[{j}]")
        ax.legend(fontsize="small")
    else:
        ax.plot(series[x], values)
    ax.set_xlabel(_label(x, units.get(x, "")))
    ax.set_ylabel(_label(name, units.get(name, "")))
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def concentration_figure(path: str | Path) -> Figure:
    """C (3.2) against L/W, as in the paper's migration figures."""
    return series_figure(path, "C")


def velocity_profile_figure(path: str | Path, rows: int = 5) -> Figure:
    """u_x across the channel at up to ``rows`` profile steps, the last one included."""
    prof = read_profiles(path)
    if "velocity" not in prof or "y" not in prof or len(prof.get("step", [])) == 0:
        raise PlotUnavailable("the result has no velocity profile yet")
    steps, velocity, y = prof["step"], prof["velocity"], prof["y"]
    count = len(steps)
    n = min(rows, count)
    picks = sorted({round(i * (count - 1) / max(1, n - 1)) for i in range(n)})
    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.add_subplot()
    for i in picks:
        ax.plot(velocity[i], y, label=f"step {int(steps[i])}")
    ax.set_xlabel("u_x (m/s)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


PLOTS = {"C": concentration_figure, "velocity_profile": velocity_profile_figure}
#: What ``lbdem plot`` draws by default, where the result has the data.
BASIC = ("C", "velocity_profile", "mean_velocity")


def figure(path: str | Path, name: str) -> Figure:
    """A named plot: 'C', 'velocity_profile', or any series name against L/W."""
    if name in PLOTS:
        return PLOTS[name](path)
    return series_figure(path, name)


def png(fig: Figure) -> bytes:
    """The figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _label(name: str, unit: str) -> str:
    return f"{name} ({unit})" if unit and unit != "1" else name
