"""The suspension's viscosity (issue 22, item 1): the channel's eta_s = G W^2 / (12 <u>) (the
paper's section 2.4) of monodisperse suspensions between rough walls, a = 4 dx, W/a = 16, the
fitted radius, against Einstein-Batchelor at phi = 0.1 and Krieger-Dougherty (phi_rcp = 0.634,
(2.13)) at phi = 0.3, as cases/verification/viscosity.py measures it (docs/verification/
viscosity.md), in a smaller box (X = Z = 6 a) and a shorter window (t nu / W^2 = 0.3 to 0.45),
one seed each.

eta_s is taken over the clear channel's between the same rough walls (one sphere on the
mid-plane: 0.90 at W/a = 16, the walls' no-slip planes lie inside the sphere layers), so that
what is held is the particles' share. The tolerances: see TOLERANCE."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "cases" / "verification"))
import viscosity as v  # noqa: E402

W_A, BOX_A, T_END = 16, 6, 0.45
SEED = 1
# |eta_s / eta_clear / reference - 1| allowed. The stationary runs at W/a = 16 and phi 0.3 (this
# box, seed 1: -5.0% against Krieger-Dougherty; the ladder's X = Z = 8 a, seed 1: +3.3%) have a
# standard deviation of 5.9%: three of them, 0.18. At phi 0.1, this box: +6.5% against
# Einstein-Batchelor (the particle-free layer at the walls and the clear channel's own
# start-up left in the window), and 3 x the ladder's seed scatter there (about 2%): 0.12.
# A packing whose eta_s keeps rising (the ladder's seed 2 at phi 0.3: +28% over its window,
# docs/verification/viscosity.md) is no measurement of a viscosity: TREND refuses it.
TOLERANCE = {0.1: 0.12, 0.3: 0.18}
TREND = 0.02  # the corrected series' change over the window (this box's runs: 0.2% to 0.7%)


def reference(phi: float) -> float:
    return v.einstein_batchelor(phi) if phi <= 0.1 else v.krieger_dougherty(phi)


def measure(tmp: Path, phi: float, args: tuple[str, ...] = ()) -> float:
    c = v.case(phi, W_A, SEED, t_end=T_END, box_a=BOX_A)
    r = v.solve(c, tmp / f"phi{phi:g}{''.join(args)}", args)
    w = v.window(r, v.T0, T_END)
    assert abs(w["trend"]) < TREND, (phi, args, w)  # a steady eta_s, not a jamming packing
    assert abs(w.get("C_drift", 0.0)) < 1e-3, (phi, args, w)  # before migration moves C
    return w["corrected"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("viscosity")
    clear = measure(tmp, 0.0)
    out = {phi: measure(tmp, phi) / clear for phi in (0.1, 0.3)}
    out["halved"] = measure(tmp, 0.3, ("-psm_force_scale", "0.5")) / clear
    out["clear"] = clear
    return out


@pytest.mark.parametrize("phi", [0.1, 0.3])
def test_viscosity_against_theory(runs, phi):
    assert abs(runs[phi] / reference(phi) - 1) <= TOLERANCE[phi], (runs, TOLERANCE)


def test_halved_coupling_force_is_outside_the_tolerance(runs):
    """-psm_force_scale 0.5 halves B (2.8) at the particles' nodes: they turn half porous."""
    assert abs(runs["halved"] / reference(0.3) - 1) > TOLERANCE[0.3], (runs, TOLERANCE)
