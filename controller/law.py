"""The delayed feedback law (26) and its derivative channel; pure functions, no I/O.

    u(t) = K0 z'(t - tau) + K1 z(t - tau) - K1 Omega0,     Omega(t) = Omega0 + u(t)   (26), (6)

with the paper's gains K0 = -0.1264, K1 = 0.3984 (sec. 5) as the default.

The derivative channel.  The published gains put the closed-loop difference operator
at d - b K0 = -0.7396 + 5.8523 * 0.1264 ~ 1e-4: the K0 term cancels the neutral term of
(7).  That cancellation only happens if z'(t - tau) is the derivative *at* t - tau.  A
backward difference (z(t-tau) - z(t-tau-h)) / h is the derivative half a sample earlier,
and that half-sample lag leaves a residual neutral term; a centred difference
(z(t-tau+h) - z(t-tau-h)) / 2h is aligned in time and real-valued in frequency (gain
sin(wh)/(wh) in [0, 1]), so the neutral coefficient stays between d and d - b K0.
Because the law looks tau into the past, the sample after t - tau is already known: the
centred difference is causal here.  :func:`centered_derivative` is that estimate;
``backward_derivative`` exists to show what goes wrong without it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PAPER_K0 = -0.1264
PAPER_K1 = 0.3984


@dataclass(frozen=True)
class DelayedFeedbackGains:
    """Gains of (20)/(26): ``k0`` on z'(t - tau), ``k1`` on z(t - tau) - Omega0."""

    k0: float = PAPER_K0
    k1: float = PAPER_K1

    def __post_init__(self) -> None:
        for name in ("k0", "k1"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"gain {name} must be finite, got {value!r}")


def delayed_feedback(
    gains: DelayedFeedbackGains, z_delayed: float, zdot_delayed: float, omega0: float
) -> float:
    """u(t) of (26) from z(t - tau), z'(t - tau) and the setpoint Omega0."""
    return gains.k0 * zdot_delayed + gains.k1 * (z_delayed - omega0)


def top_drive_command(
    gains: DelayedFeedbackGains, z_delayed: float, zdot_delayed: float, omega0: float
) -> float:
    """Omega(t) = Omega0 + u(t), eq. (6) with (26)."""
    return omega0 + delayed_feedback(gains, z_delayed, zdot_delayed, omega0)


def centered_derivative(z_before: float, z_after: float, spacing: float) -> float:
    """z'(t) from z(t - spacing) and z(t + spacing): time-aligned, second order."""
    return (z_after - z_before) / (2.0 * spacing)


def backward_derivative(z_before: float, z_now: float, spacing: float) -> float:
    """(z(t) - z(t - spacing)) / spacing: lags by half a sample; kept for comparison only."""
    return (z_now - z_before) / spacing
