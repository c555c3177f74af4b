"""``softspeed``: SoftSpeed-style PI speed loop on the string-top speed, tuned soft
(NOV SoftSpeed; Dwars, "Recent advances in soft torque rotary systems", SPE/IADC 173037,
2015; the "tuned PI" of the NORCE open drilling simulator).

The PI acts as a drive torque, realised through the coupling c_a of the top (2):

    T_d = P (z_ref - v) + Ki int (z_ref - v),     Omega = v + T_d / c_a,

so that the surface torque S = c_a (Omega - v) is T_d.  A proportional gain comparable to
zeta makes the top nearly absorbing for torsional waves (a damper of P against a string
of impedance zeta), the integral gives the low-frequency stiffness that breaks a stuck
bit free and removes the steady-state error.  Tuning rule: P = ``p_factor`` zeta,
Ki = ``i_factor`` zeta w1, w1 the first torsional mode of the well
(:func:`rigkit.well.first_torsional_mode`); 1.5 and 0.2 by default.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec, register
from rigkit.settings import Settings, setting
from rigkit.well import first_torsional_mode

P_SETPOINT, P_P, P_KI, P_CA, P_MIN, P_MAX = range(6)
S_INT = 2
MAX_P_FACTOR = 10.0
MAX_I_FACTOR = 5.0


@dataclass(frozen=True)
class SoftSpeedTuning(Settings):
    SECTION = "law.softspeed"

    p_factor: float = setting(1.5, gt=0.0, le=MAX_P_FACTOR, help="P in units of zeta")
    i_factor: float = setting(0.2, ge=0.0, le=MAX_I_FACTOR, help="K_i in units of zeta w1")


@register
class SoftSpeedLaw(KernelLaw):
    name = "softspeed"
    Tuning = SoftSpeedTuning
    STATE_SIZE = 3
    reads_bit_speed = False
    reads_surface = True

    @staticmethod
    def pack(tuning: SoftSpeedTuning, context: LawContext) -> Sequence[float]:
        zeta = context.well.constants().impedance
        return (
            context.setpoint,
            tuning.p_factor * zeta,
            tuning.i_factor * zeta * first_torsional_mode(context.well),
            context.well.top_damping_n_m_s,
            context.min_speed,
            context.max_speed,
        )

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        error = p[P_SETPOINT] - v
        torque = p[P_P] * error + s[S_INT]
        target = v + torque / p[P_CA]
        if p[P_MIN] < target < p[P_MAX]:
            s[S_INT] += p[P_KI] * error * dt
        s[S_U] = target - p[P_SETPOINT]
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_INT] = p[P_CA] * (command - v) - p[P_P] * (p[P_SETPOINT] - v)
        s[S_GUARD] = 0.0
