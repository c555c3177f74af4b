"""What the surface-signal baselines share: a speed trim, and a high-passed feedback on it.

``SurfaceTrimLaw``: state slot ``S_I`` is the speed trim I' = trim_rate (z_ref - v) on the
string-top speed v (the only speed a rig without downhole data has); it follows the top
drive while feedback is off, and is the fallback speed.

``HighPassTrimLaw``: Omega = I + g (x - LP[x]), x a surface signal (the torque S, or the
up-going wave phi' = (v - S / zeta) / 2 of :mod:`.terms`), LP a first-order low-pass of
time constant T; the SoftTorque and Z-Torque styles differ only in x, g and T.
"""

from __future__ import annotations

from collections.abc import Sequence

from controller.laws.base import S_GUARD, S_U, KernelLaw, LawContext, Vec
from rigkit.settings import setting

S_I, S_LP = 2, 3
P_SETPOINT, P_TRIM, P_G, P_ZETA, P_TIME, P_MIN, P_MAX, P_WAVE = range(8)
MAX_TRIM_RATE = 5.0  # 1/s: a trim faster than the first torsional mode is no trim
MAX_FILTER_TIME_S = 3600.0


def trim_rate_setting() -> float:
    """The declared ``trim_rate`` of a law that trims the request on surface signals."""
    field: float = setting(
        0.3, unit="1/s", ge=0.0, le=MAX_TRIM_RATE, help="rate of the slow trim to the request"
    )
    return field


class SurfaceTrimLaw(KernelLaw):
    reads_bit_speed = False
    reads_surface = True

    def hold(self, command: float) -> None:
        self.state[S_I] = command

    def fallback_speed(self) -> float:
        return float(self.state[S_I])


class HighPassTrimLaw(SurfaceTrimLaw):
    STATE_SIZE = 4

    @staticmethod
    def pack_high_pass(
        context: LawContext, trim_rate: float, gain: float, zeta: float, time_s: float, wave: bool
    ) -> Sequence[float]:
        """The kernel's parameters; ``wave``: x is phi', else the surface torque."""
        return (
            context.setpoint,
            trim_rate,
            gain,
            zeta,
            time_s,
            context.min_speed,
            context.max_speed,
            1.0 if wave else 0.0,
        )

    @staticmethod
    def update(p: Vec, s: Vec, z: float, zdot: float, v: float, tq: float, dt: float) -> float:
        x = 0.5 * (v - tq / p[P_ZETA]) if p[P_WAVE] > 0.5 else tq
        s[S_LP] += (x - s[S_LP]) * dt / (p[P_TIME] + dt)
        u = p[P_G] * (x - s[S_LP])
        target = s[S_I] + u
        if p[P_MIN] < target < p[P_MAX]:
            s[S_I] += p[P_TRIM] * (p[P_SETPOINT] - v) * dt
        s[S_U] = u
        return target

    @staticmethod
    def engage(p: Vec, s: Vec, command: float, z: float, zdot: float, v: float, tq: float) -> None:
        s[S_I] = command
        s[S_LP] = 0.5 * (v - tq / p[P_ZETA]) if p[P_WAVE] > 0.5 else tq
        s[S_GUARD] = 0.0
