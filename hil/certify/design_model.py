"""The synthesis model (18) of a well: the shifted torsional equation (7) in matrix form.

f is the deviation of the dry friction torque from its value at the operating point,
f = T_nl(z) - T_nl(z_bar), so that x = z - z_bar is measured from the closed loop's own
equilibrium (the constant part of T_nl only moves that equilibrium).  While the bit
slides forward, T_nl(z) lies in (W_ob R_b mu_cb, W_ob R_b mu_sb], hence
|f| <= W_ob R_b (mu_sb - mu_cb) whatever the operating point: that is ``f_bound``.
With C0 = -1/I_B and C1 = Upsilon/I_B, (7) is (18) with D = d, A0 = a0, A1 = a1, B = b.
"""

from __future__ import annotations

import numpy as np

from hil.certify.synthesis.certificate import LinearModel
from rigkit.well import Well


def friction_deviation_bound(well: Well) -> float:
    """W_ob R_b (mu_sb - mu_cb): the largest |T_nl(z) - T_nl(z_bar)| for a sliding bit."""
    return well.weight_on_bit_n * well.bit_radius_m * (well.mu_static - well.mu_coulomb)


def synthesis_model(well: Well) -> LinearModel:
    c = well.constants()

    def one(v: float) -> np.ndarray:
        return np.array([[v]])

    return LinearModel(
        A0=one(c.a0),
        A1=one(c.a1),
        D=one(c.d),
        B=one(c.b),
        C0=one(-1.0 / well.bha_inertia_kg_m2),
        C1=one(c.upsilon / well.bha_inertia_kg_m2),
        tau=c.tau,
        f_bound=friction_deviation_bound(well),
    )
