"""``stiff`` and ``stiff_trim``: the top drive as a stiff speed source, as most rigs run it.

``stiff``: Omega(t) = z_ref, the paper's velocity source (6) at the requested bit speed
(Omega0 of (26) with u = 0): the open loop with a bumpless start.  The coupling c_a is
viscous, so the bit settles below the request by T(z) / c_a, and below the torsional
stability limit it stick-slips (the top reflects with Upsilon = 0.74 on the paper's well).

``stiff_trim``: the same with a slow speed trim on the string-top speed v (the only speed
a rig without downhole data has), Omega = I, I' = ``trim_rate`` (z_ref - v): no steady-state
error, the same reflection.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec, register
from controller.laws.trim import S_I, SurfaceTrimLaw, trim_rate_setting
from rigkit.settings import Settings

P_SETPOINT, P_TRIM, P_MIN, P_MAX = range(4)


@dataclass(frozen=True)
class StiffTuning(Settings):
    """The stiff source has no tuning: it runs at the request."""

    SECTION = "law.stiff"


@register
class StiffLaw(KernelLaw):
    name = "stiff"
    Tuning = StiffTuning
    reads_bit_speed = False

    @staticmethod
    def pack(tuning: StiffTuning, context: LawContext) -> Sequence[float]:
        return (context.setpoint,)

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        s[S_U] = 0.0
        return p[P_SETPOINT]

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_GUARD] = 0.0


@dataclass(frozen=True)
class StiffTrimTuning(Settings):
    SECTION = "law.stiff_trim"

    trim_rate: float = trim_rate_setting()


@register
class StiffTrimLaw(SurfaceTrimLaw):
    name = "stiff_trim"
    Tuning = StiffTrimTuning
    STATE_SIZE = 3

    @staticmethod
    def pack(tuning: StiffTrimTuning, context: LawContext) -> Sequence[float]:
        return (context.setpoint, tuning.trim_rate, context.min_speed, context.max_speed)

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        target = s[S_I]
        if p[P_MIN] < target < p[P_MAX]:
            s[S_I] += p[P_TRIM] * (p[P_SETPOINT] - v) * dt
        s[S_U] = target - p[P_SETPOINT]
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_I] = command
        s[S_GUARD] = 0.0
