"""Timestamped delay line: z(t - tau) and z'(t - tau) from irregular, late, reordered samples.

Samples are kept sorted by the time they were *taken*, whatever order they arrived in.
The law (26) needs z and z' at exactly t - tau, which lies tau in the past: as long as
the transport latency is below tau, samples exist on both sides of that instant, so the
line fits a quadratic by least squares to the samples inside a window centred on it and
reads z and z' off the fit.  Centred, the fit's derivative is (nearly) zero-phase: it is
the derivative *at* t - tau, which the neutral cancellation d - b K0 ~ 0 needs (see
:mod:`controller.law`), and it averages noise and quantisation over the window.

A window that holds too few samples around t - tau (dropouts) is widened, up to
``MAX_WIDENING`` times, before giving up.  When there is no sample after t - tau at all
(latency above tau), the newest samples are extrapolated linearly for at most
``max_extrapolation_s`` and the result is marked ``extrapolated``; beyond that it is
``unavailable`` with reason ``late``; a gap that no widening bridges is ``unavailable``
with reason ``gap``.  The caller decides what to do (hold or fall back).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

INTERPOLATED = "interpolated"
EXTRAPOLATED = "extrapolated"
UNAVAILABLE = "unavailable"
MIN_FIT_SAMPLES = 3
MAX_WIDENING = 4
LATE = "late"
GAP = "gap"


@dataclass(frozen=True)
class DelayedValue:
    z: float
    zdot: float
    kind: str
    samples: int
    reason: str = ""


class DelayLine:
    """Samples (t_ns, z) over the last ``horizon_s``; evaluation by centred local fits."""

    def __init__(self, horizon_s: float, window_s: float, max_extrapolation_s: float):
        if not (horizon_s > 0 and window_s > 0 and max_extrapolation_s >= 0):
            raise ValueError("horizon and window must be > 0, extrapolation >= 0")
        self.horizon_ns = int(horizon_s * 1e9)
        self.half_window_ns = int(window_s * 0.5e9)
        self.max_extrapolation_ns = int(max_extrapolation_s * 1e9)
        self._t: list[int] = []
        self._z: list[float] = []

    def __len__(self) -> int:
        return len(self._t)

    @property
    def newest_ns(self) -> int | None:
        return self._t[-1] if self._t else None

    def push(self, t_ns: int, z: float) -> bool:
        """Insert a sample; False for a duplicate instant or one older than the horizon."""
        if self._t and t_ns < self._t[-1] - self.horizon_ns:
            return False
        i = bisect.bisect_left(self._t, t_ns)
        if i < len(self._t) and self._t[i] == t_ns:
            return False
        self._t.insert(i, t_ns)
        self._z.insert(i, z)
        cutoff = self._t[-1] - self.horizon_ns
        if self._t[0] < cutoff:
            drop = bisect.bisect_left(self._t, cutoff)
            del self._t[:drop]
            del self._z[:drop]
        return True

    def clear(self) -> None:
        self._t.clear()
        self._z.clear()

    def evaluate(self, t_query_ns: int) -> DelayedValue:
        """z and z' at ``t_query_ns``."""
        if not self._t:
            return DelayedValue(0.0, 0.0, UNAVAILABLE, 0, LATE)
        newest = self._t[-1]
        if newest >= t_query_ns:
            for widening in range(1, MAX_WIDENING + 1):
                half = widening * self.half_window_ns
                lo = bisect.bisect_left(self._t, t_query_ns - half)
                hi = bisect.bisect_right(self._t, t_query_ns + half)
                has_after = self._t[hi - 1] >= t_query_ns if hi > 0 else False
                has_before = self._t[lo] <= t_query_ns if lo < len(self._t) else False
                if hi - lo >= MIN_FIT_SAMPLES and has_after and has_before:
                    z, zdot = _fit(self._t[lo:hi], self._z[lo:hi], t_query_ns, degree=2)
                    return DelayedValue(z, zdot, INTERPOLATED, hi - lo)
            return DelayedValue(0.0, 0.0, UNAVAILABLE, 0, GAP)
        if t_query_ns - newest <= self.max_extrapolation_ns:
            start = bisect.bisect_left(self._t, newest - 2 * self.half_window_ns)
            if len(self._t) - start >= 2:
                z, zdot = _fit(self._t[start:], self._z[start:], t_query_ns, degree=1)
                return DelayedValue(z, zdot, EXTRAPOLATED, len(self._t) - start)
        return DelayedValue(0.0, 0.0, UNAVAILABLE, 0, LATE)


def _fit(t_ns: list[int], z: list[float], t0_ns: int, degree: int) -> tuple[float, float]:
    """Least-squares polynomial in s = t - t0 (seconds); returns its value and slope at 0."""
    s = (np.asarray(t_ns, dtype=np.int64) - t0_ns) * 1e-9
    y = np.asarray(z, dtype=float)
    deg = min(degree, len(s) - 1)
    scale = max(float(np.max(np.abs(s))), 1e-9)
    vander = np.vander(s / scale, deg + 1, increasing=True)
    coef, *_ = np.linalg.lstsq(vander, y, rcond=None)
    slope = coef[1] / scale if deg >= 1 else 0.0
    return float(coef[0]), float(slope)
