"""Constant-memory statistics of durations: a fixed-bin histogram with exact max and count."""

from __future__ import annotations

import math

import numpy as np

# (resolution_s, limit_s) of the histograms the services report, and a review recomputes
LOOP_HISTOGRAM = (1e-6, 1.0)  # lateness and compute time of a control period
LATENCY_HISTOGRAM = (1e-5, 5.0)  # a measurement's age on arrival


class DurationHistogram:
    """Durations in seconds: bins of ``resolution_s`` up to ``limit_s``, then an overflow bin."""

    def __init__(self, resolution_s: float = 1e-5, limit_s: float = 1.0):
        self.resolution = resolution_s
        self.bins = np.zeros(math.ceil(limit_s / resolution_s) + 1, dtype=np.int64)
        self.count = 0
        self.maximum = 0.0
        self.total = 0.0

    def add(self, seconds: float) -> None:
        value = max(0.0, seconds)
        i = min(int(value / self.resolution), self.bins.size - 1)
        self.bins[i] += 1
        self.count += 1
        self.total += value
        self.maximum = max(self.maximum, value)

    def percentile(self, q: float) -> float:
        """Upper edge of the bin holding the q-th percentile (q in [0, 100])."""
        if self.count == 0:
            return math.nan
        rank = q / 100.0 * self.count
        i = int(np.searchsorted(np.cumsum(self.bins), max(rank, 1), side="left"))
        if i >= self.bins.size - 1:
            return self.maximum
        return min((i + 1) * self.resolution, self.maximum)

    def summary(self, scale: float = 1e3) -> dict[str, float | int]:
        """p50/p99/max/mean, in milliseconds by default."""
        if self.count == 0:
            return {"count": 0}
        return {
            "count": self.count,
            "p50": self.percentile(50) * scale,
            "p99": self.percentile(99) * scale,
            "max": self.maximum * scale,
            "mean": self.total / self.count * scale,
        }
