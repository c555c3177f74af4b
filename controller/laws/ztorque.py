"""``ztorque``: Z-Torque-style impedance matching at the top (Shell Z-Torque; Kyllingstad,
"A comparison of stick-slip mitigation tools", SPE/IADC 184658, 2017).

The top drive absorbs a share ``gain`` of the up-going torsional wave measured at the
surface, phi' = (v - S / zeta) / 2 (:mod:`.terms`), above a high-pass corner, and holds the
request with a slow trim on the string-top speed:

    Omega = I + gain (Upsilon / c) HP[phi'],     I' = trim_rate (z_ref - v),

HP a first-order high-pass of time constant ``hp_time_s``.  ``gain`` = 1 absorbs the wave
completely (reflection 0), 0 is the stiff top (reflection -Upsilon); inside (0, 2) the
reflection |Upsilon (1 - gain)| is below the stiff top's.  Defaults: gain 0.7, 15 s,
0.3 /s.  The rule needs only zeta and c_a of the well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import LawContext, register
from controller.laws.trim import MAX_FILTER_TIME_S, HighPassTrimLaw, trim_rate_setting
from rigkit.settings import Settings, setting


@dataclass(frozen=True)
class ZTorqueTuning(Settings):
    SECTION = "law.ztorque"

    gain: float = setting(0.7, gt=0.0, lt=2.0, help="share of the up-going wave absorbed")
    hp_time_s: float = setting(
        15.0, unit="s", gt=0.0, le=MAX_FILTER_TIME_S, help="the wave's high-pass"
    )
    trim_rate: float = trim_rate_setting()


@register
class ZTorqueLaw(HighPassTrimLaw):
    name = "ztorque"
    Tuning = ZTorqueTuning

    @staticmethod
    def pack(tuning: ZTorqueTuning, context: LawContext) -> Sequence[float]:
        terms = context.well.constants()
        gain = tuning.gain * terms.upsilon / terms.top_transmission
        return HighPassTrimLaw.pack_high_pass(
            context, tuning.trim_rate, gain, terms.impedance, tuning.hp_time_s, wave=True
        )
