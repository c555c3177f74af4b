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

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec, register
from controller.laws.stiff import check_trim_rate
from controller.laws.terms import StringTerms
from controller.settings import require

P_SETPOINT, P_TRIM, P_G, P_ZETA, P_HP, P_MIN, P_MAX = range(7)
S_I, S_LP = 2, 3


@dataclass(frozen=True)
class ZTorqueTuning:
    gain: float = 0.7
    hp_time_s: float = 15.0
    trim_rate: float = 0.3  # 1/s

    def __post_init__(self) -> None:
        require(0.0 < self.gain < 2.0, f"law.gain: must lie in (0, 2), got {self.gain!r}")
        require(self.hp_time_s > 0.0, f"law.hp_time_s: must be > 0, got {self.hp_time_s!r}")
        check_trim_rate(self.trim_rate)


@register
class ZTorqueLaw(KernelLaw):
    name = "ztorque"
    Tuning = ZTorqueTuning
    STATE_SIZE = 4
    reads_bit_speed = False
    reads_surface = True

    @staticmethod
    def pack(tuning: ZTorqueTuning, context: LawContext) -> Sequence[float]:
        terms = StringTerms.of(context)
        return (
            context.setpoint,
            tuning.trim_rate,
            tuning.gain * terms.upsilon / terms.transmission,
            terms.impedance,
            tuning.hp_time_s,
            context.min_speed,
            context.max_speed,
        )

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        upgoing = 0.5 * (v - tq / p[P_ZETA])
        s[S_LP] += (upgoing - s[S_LP]) * dt / (p[P_HP] + dt)
        u = p[P_G] * (upgoing - s[S_LP])
        target = s[S_I] + u
        if p[P_MIN] < target < p[P_MAX]:
            s[S_I] += p[P_TRIM] * (p[P_SETPOINT] - v) * dt
        s[S_U] = u
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_I] = command
        s[S_LP] = 0.5 * (v - tq / p[P_ZETA])
        s[S_GUARD] = 0.0

    def hold(self, command: float) -> None:
        self.state[S_I] = command

    def fallback_speed(self) -> float:
        return float(self.state[S_I])
