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

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec, register
from controller.laws.stiff import check_trim_rate
from controller.laws.terms import StringTerms
from controller.settings import SettingsError, require

P_SETPOINT, P_TRIM, P_K, P_LP, P_MIN, P_MAX = range(6)
S_I, S_LP = 2, 3
MAX_K_FACTOR = 2.0  # twice the absorbing gain: the top reflects with r = Upsilon / (1 + 2 Upsilon)


@dataclass(frozen=True)
class SoftTorqueTuning:
    k_factor: float = 0.5  # k in units of 1 / zeta - 1 / c_a
    lp_time_s: float = 10.0
    trim_rate: float = 0.3  # 1/s

    def __post_init__(self) -> None:
        require(
            0.0 < self.k_factor <= MAX_K_FACTOR,
            f"law.k_factor: must lie in (0, {MAX_K_FACTOR:g}], got {self.k_factor!r}",
        )
        require(self.lp_time_s > 0.0, f"law.lp_time_s: must be > 0, got {self.lp_time_s!r}")
        check_trim_rate(self.trim_rate)


@register
class SoftTorqueLaw(KernelLaw):
    name = "softtorque"
    Tuning = SoftTorqueTuning
    STATE_SIZE = 4
    reads_bit_speed = False
    reads_surface = True

    @staticmethod
    def pack(tuning: SoftTorqueTuning, context: LawContext) -> Sequence[float]:
        terms = StringTerms.of(context)
        if terms.top_damping <= terms.impedance:
            raise SettingsError(
                f"string.top_damping_n_m_s: c_a = {terms.top_damping:g} N m s does not exceed "
                f"zeta = {terms.impedance:.4g} N m s; the softtorque rule "
                "k = k_factor (1/zeta - 1/c_a) is undefined"
            )
        k = tuning.k_factor * (1.0 / terms.impedance - 1.0 / terms.top_damping)
        return (
            context.setpoint,
            tuning.trim_rate,
            k,
            tuning.lp_time_s,
            context.min_speed,
            context.max_speed,
        )

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        s[S_LP] += (tq - s[S_LP]) * dt / (p[P_LP] + dt)
        u = -p[P_K] * (tq - s[S_LP])
        target = s[S_I] + u
        if p[P_MIN] < target < p[P_MAX]:
            s[S_I] += p[P_TRIM] * (p[P_SETPOINT] - v) * dt
        s[S_U] = u
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_I] = command
        s[S_LP] = tq
        s[S_GUARD] = 0.0

    def hold(self, command: float) -> None:
        self.state[S_I] = command

    def fallback_speed(self) -> float:
        return float(self.state[S_I])
