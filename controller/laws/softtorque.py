"""``softtorque``: SoftTorque-style torque feedback at the top (Kyllingstad and Nessjoen,
"A new stick-slip prevention system", SPE/IADC 119660, 2009; Shell's SoftTorque).

    Omega = I - k (S - LP[S]),     I' = trim_rate (z_ref - v),

S the surface torque, v the string-top speed, LP a first-order low-pass of time constant
``lp_time_s``.  The torque term makes the top soft for torsional waves: with the top's
transmission c = c_a / (c_a + zeta) it reflects an up-going wave with
r = (c k zeta - Upsilon) / (1 + c k zeta), zero at k = 1 / zeta - 1 / c_a (:mod:`.terms`).
The tuning rule is k = ``k_factor`` (1 / zeta - 1 / c_a), k_factor = 0.5 by default (half
the absorbing gain: the top stays stiff enough to break a stuck bit free), and it is
undefined for a well whose top damping c_a does not exceed zeta.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import LawContext, register
from controller.laws.trim import MAX_FILTER_TIME_S, HighPassTrimLaw, trim_rate_setting
from rigkit.settings import Settings, SettingsError, setting

MAX_K_FACTOR = 2.0  # twice the absorbing gain: the top reflects with r = Upsilon / (1 + 2 Upsilon)


@dataclass(frozen=True)
class SoftTorqueTuning(Settings):
    SECTION = "law.softtorque"

    k_factor: float = setting(
        0.5, gt=0.0, le=MAX_K_FACTOR, help="k in units of 1 / zeta - 1 / c_a (1: absorbing)"
    )
    lp_time_s: float = setting(
        10.0, unit="s", gt=0.0, le=MAX_FILTER_TIME_S, help="the torque's low-pass"
    )
    trim_rate: float = trim_rate_setting()


@register
class SoftTorqueLaw(HighPassTrimLaw):
    name = "softtorque"
    Tuning = SoftTorqueTuning

    @staticmethod
    def pack(tuning: SoftTorqueTuning, context: LawContext) -> Sequence[float]:
        zeta, c_a = context.well.constants().impedance, context.well.top_damping_n_m_s
        if c_a <= zeta:
            raise SettingsError(
                f"string.top_damping_n_m_s: c_a = {c_a:g} N m s does not exceed "
                f"zeta = {zeta:.4g} N m s; the softtorque rule "
                "k = k_factor (1/zeta - 1/c_a) is undefined"
            )
        k = tuning.k_factor * (1.0 / zeta - 1.0 / c_a)
        return HighPassTrimLaw.pack_high_pass(
            context, tuning.trim_rate, -k, zeta, tuning.lp_time_s, wave=False
        )
