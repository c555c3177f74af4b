"""``paper``: the delayed feedback law (26) exactly as printed.

    u(t) = K0 z'(t - tau) + K1 z(t - tau) - K1 Omega0,     Omega(t) = Omega0 + u(t)   (26), (6)

with the paper's gains K0 = -0.1264, K1 = 0.3984 (sec. 5) as the default and Omega0 the
``setpoint``.  The published gains put the closed-loop difference operator at
d - b K0 ~ 1e-4: the K0 term cancels the neutral term of (7), which only happens if
z'(t - tau) is the derivative *at* t - tau (see :mod:`controller.delay_line`).  Kept for
comparison: on the default well it stalls the bit for Omega0 <= 10 rad/s and settles
below Omega0 (no integral action; README, "What matches the paper").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec, register
from rigkit.settings import Settings, setting

PAPER_K0 = -0.1264
PAPER_K1 = 0.3984

P_K0, P_K1, P_SETPOINT = 0, 1, 2


@dataclass(frozen=True)
class PaperTuning(Settings):
    """Gains of (20)/(26): ``k0`` on z'(t - tau), ``k1`` on z(t - tau) - Omega0."""

    SECTION = "law.paper"

    k0: float = setting(PAPER_K0, unit="s", help="K0 of (26), on z'(t - tau)")
    k1: float = setting(PAPER_K1, help="K1 of (26), on z(t - tau) - Omega0")


@register
class PaperLaw(KernelLaw):
    name = "paper"
    Tuning = PaperTuning

    @staticmethod
    def pack(tuning: PaperTuning, context: LawContext) -> Sequence[float]:
        return (tuning.k0, tuning.k1, context.setpoint)

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        u = p[P_K0] * zdot + p[P_K1] * (z - p[P_SETPOINT])
        s[S_U] = u
        s[S_GUARD] = 0.0
        return p[P_SETPOINT] + u

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_GUARD] = 0.0
