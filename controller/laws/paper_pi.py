"""``paper_pi``: (26) about the requested bit speed, with integral action and a stall guard.

    Omega(t) = I(t) + K0 z'(t - tau) + K1 (z(t - tau) - z_ref),   I' = K_i (z_ref - z(t - tau))

tracks the requested bit speed z_ref (``setpoint``) with no steady-state error, which (26)
cannot (the coupling c_a is viscous).  The integrator stops while the target is saturated
(anti-windup).  The stall guard: while the bit is stuck (z <= ``stick_threshold``) the
target never goes below ``stall_guard_speed``; above W_ob R_b mu_sb / c_a (6.06 rad/s on
the default well) the string torque must eventually break the bit free, where the
literal (26) holds it stuck for ever at Omega0 (1 - K1).  On engagement the integrator is
set so that the first target is the top drive's present speed (bumpless), and while
feedback is not running it follows the top drive, so that the fallback speed (the
integrator) is the setpoint expressed as a top-drive speed.

This was the product law before ``product`` (:mod:`.product`) matched the top's impedance;
on the default well it holds requests from 4.5 rad/s up.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec, register
from controller.laws.paper import PAPER_K0, PAPER_K1
from rigkit.settings import MAX_SPEED_RAD_S, Settings, setting

P_K0, P_K1, P_SETPOINT, P_KI, P_GUARD, P_STICK, P_MIN, P_MAX = range(8)
S_I = 2


@dataclass(frozen=True)
class PaperPiTuning(Settings):
    SECTION = "law.paper_pi"

    k0: float = setting(PAPER_K0, unit="s", help="K0 of (26), on z'(t - tau)")
    k1: float = setting(PAPER_K1, help="K1 of (26), on z(t - tau) - Omega0")
    integral_gain: float = setting(
        0.3, unit="1/s", ge=0.0, le=100.0, help="K_i of the added integral"
    )
    stall_guard_speed: float = setting(
        6.7,
        unit="rad/s",
        ge=0.0,
        le=MAX_SPEED_RAD_S,
        help="the guard's hold on a stuck bit, above W R mu_s / c_a",
    )


@register
class PaperPiLaw(KernelLaw):
    name = "paper_pi"
    Tuning = PaperPiTuning
    STATE_SIZE = 3

    def __init__(self, tuning: PaperPiTuning, context: LawContext):
        super().__init__(tuning, context)
        self.state[S_I] = context.setpoint

    @staticmethod
    def pack(tuning: PaperPiTuning, context: LawContext) -> Sequence[float]:
        return (
            tuning.k0,
            tuning.k1,
            context.setpoint,
            tuning.integral_gain,
            tuning.stall_guard_speed,
            context.stick_threshold,
            context.min_speed,
            context.max_speed,
        )

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        u = p[P_K0] * zdot + p[P_K1] * (z - p[P_SETPOINT])
        s[S_U] = u
        target = s[S_I] + u
        if p[P_MIN] < target < p[P_MAX]:
            s[S_I] += p[P_KI] * (p[P_SETPOINT] - z) * dt
        if z <= p[P_STICK] and target < p[P_GUARD]:
            s[S_GUARD] = 1.0
            s[S_I] = max(s[S_I], p[P_GUARD] - u)
            return p[P_GUARD]
        s[S_GUARD] = 0.0
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_I] = command - (p[P_K0] * zdot + p[P_K1] * (z - p[P_SETPOINT]))
        s[S_GUARD] = 0.0

    def guard_event(self) -> str:
        return f"stall guard: bit stuck, holding >= {self.tuning.stall_guard_speed:g} rad/s"

    def hold(self, command: float) -> None:
        self.state[S_I] = command

    def fallback_speed(self) -> float:
        return float(self.state[S_I])
