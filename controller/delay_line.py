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
import math
from dataclasses import dataclass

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
    t_ns: int | None = None  # the instant z describes when it is not the one asked for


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

    @property
    def oldest_ns(self) -> int | None:
        return self._t[0] if self._t else None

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

    def span(self, t0_ns: int, t1_ns: int) -> tuple[float, float, int]:
        """Smallest and largest z taken in [t0, t1], and how many samples."""
        lo = bisect.bisect_left(self._t, t0_ns)
        hi = bisect.bisect_right(self._t, t1_ns)
        if hi <= lo:
            return math.nan, math.nan, 0
        values = self._z[lo:hi]
        return min(values), max(values), hi - lo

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
    """Least-squares polynomial (degree 1 or 2) in s = t - t0; its value and slope at s = 0.

    The normal equations are solved in closed form (Cramer's rule on at most 3 x 3) with
    s scaled to [-1, 1]: this runs every control period, and a general solver costs more
    than the whole rest of the tick.
    """
    span = max(abs(t - t0_ns) for t in t_ns) or 1
    s = [(t - t0_ns) / span for t in t_ns]
    n = float(len(s))
    s1 = sum(s)
    s2 = sum(x * x for x in s)
    y0 = sum(z)
    y1 = sum(x * y for x, y in zip(s, z, strict=True))
    s3 = sum(x**3 for x in s)
    s4 = sum(x**4 for x in s)
    y2 = sum(x * x * y for x, y in zip(s, z, strict=True))
    c0, c1 = solve_fit(n, s1, s2, s3, s4, y0, y1, y2, degree >= 2 and len(s) >= 3)
    return c0, c1 * 1e9 / span  # d/dt = d/ds * ds/dt


def solve_fit(
    n: float,
    s1: float,
    s2: float,
    s3: float,
    s4: float,
    y0: float,
    y1: float,
    y2: float,
    quadratic: bool,
) -> tuple[float, float]:
    """The normal equations of the fit from its sums (s^k and s^k y over the samples):
    value and slope in s at s = 0; the line when ``quadratic`` is false or the quadratic's
    determinant vanishes, the mean when the line's does.  Pure arithmetic, so the compiled
    engine compiles this same function."""
    if quadratic:
        det = n * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
        if abs(det) > 1e-12 * max(1.0, n) ** 3:
            c0 = y0 * (s2 * s4 - s3 * s3) - s1 * (y1 * s4 - s3 * y2) + s2 * (y1 * s3 - s2 * y2)
            c1 = n * (y1 * s4 - s3 * y2) - y0 * (s1 * s4 - s3 * s2) + s2 * (s1 * y2 - y1 * s2)
            return c0 / det, c1 / det
    det = n * s2 - s1 * s1
    if abs(det) <= 1e-12 * max(1.0, n) ** 2:
        return y0 / n, 0.0
    c1 = (n * y1 - s1 * y0) / det
    return (y0 - c1 * s1) / n, c1
