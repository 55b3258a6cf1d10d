"""The suspension's viscosity (issue 22, item 1): the channel's eta_s = G W^2 / (12 <u>) (the
paper's section 2.4) of monodisperse suspensions between rough walls, a = 4 dx, W/a = 16, the
fitted radius, against Einstein-Batchelor at phi = 0.1 and Krieger-Dougherty (phi_rcp = 0.634,
(2.13)) at phi = 0.3, as cases/verification/viscosity.py measures it (docs/verification/
viscosity.md), in a smaller box (X = Z = 6 a) and a shorter window (t nu / W^2 = 0.2 to 0.35),
one seed each; the four runs two at a time.

eta_s is taken over the clear channel's between the same rough walls (one sphere on the
mid-plane: 0.90 at W/a = 16, the walls' no-slip planes lie inside the sphere layers), so that
what is held is the particles' share. The tolerances: see TOLERANCE."""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "cases" / "verification"))
import viscosity as v  # noqa: E402

W_A, BOX_A, T0, T_END = 16, 6, 0.2, 0.35
SEED = 1
# eta_s / eta_clear / reference - 1 allowed, (below, above). From the ladder (X = Z = 8 a, seeds
# 1-3; docs/verification/viscosity.md), not from these runs:
# - phi 0.3: the walls lower the channel's value below the bulk's: by 16% at W/a 16 (the ladder's
#   two widths, 2.35 at W/a 16 and 2.50 at 24, fitted as 1 - 2.6 a / W), and one seed scatters by
#   4.5% (the ladder's sd): (16% + 2 sd, 2 sd) = (0.25, 0.09). The halved force is -39% here.
# - phi 0.1: the ladder's mean is on Einstein-Batchelor (+0.2%), the walls' share is inside one
#   seed's scatter of 3.4%: 3 sd either way, 0.10.
TOLERANCE = {0.1: (0.10, 0.10), 0.3: (0.25, 0.09)}
TREND = 0.03  # the corrected series' change over the window: a steady eta_s, not a jamming packing


def reference(phi: float) -> float:
    return v.einstein_batchelor(phi) if phi <= 0.1 else v.krieger_dougherty(phi)


def measure(tmp: Path, phi: float, args: tuple[str, ...] = ()) -> dict[str, float]:
    c = v.case(phi, W_A, SEED, t_end=T_END, box_a=BOX_A)
    return v.window(v.solve(c, tmp / f"phi{phi:g}{''.join(args)}", args), T0, T_END)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("viscosity")
    todo = {
        "clear": (0.0, ()),
        0.1: (0.1, ()),
        0.3: (0.3, ()),
        "halved": (0.3, ("-psm_force_scale", "0.5")),
    }
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = dict(zip(todo, pool.map(lambda t: measure(tmp, *t), todo.values()), strict=True))
    clear = done["clear"]["corrected"]
    return {k: {**w, "over_clear": w["corrected"] / clear} for k, w in done.items()}


@pytest.mark.parametrize("phi", [0.1, 0.3])
def test_viscosity_against_theory(runs, phi):
    w = runs[phi]
    assert abs(w["trend"]) < TREND, w  # steady: a viscosity, not a packing still jamming
    assert abs(w["C_drift"]) < 1e-3, w  # before migration moves C
    below, above = TOLERANCE[phi]
    assert -below <= w["over_clear"] / reference(phi) - 1 <= above, (runs, TOLERANCE)


def test_halved_coupling_force_is_outside_the_tolerance(runs):
    """-psm_force_scale 0.5 halves B (2.8) at the particles' nodes: they turn half porous."""
    assert runs["halved"]["over_clear"] / reference(0.3) - 1 < -TOLERANCE[0.3][0], (runs, TOLERANCE)
