"""The metrics of :mod:`hil.evaluation.metrics`, accumulated block by block as a run streams,
so that a run of hours needs memory for one block, not for the run.

The definitions are :func:`~hil.evaluation.metrics.run_metrics`'s, on the same samples: the
window is known in advance from the run's first and last instants.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.evaluation.metrics import (
    EDGE_TOLERANCE_S,
    SETTLE_BAND,
    STICK_SLIP_MIN_FRACTION,
    STICK_SPEED_RAD_S,
    trailing_window,
)


class RunningMetrics:
    """Feed blocks of (t, z, y, S) in time order; :meth:`result` is ``run_metrics``'s dict."""

    def __init__(
        self,
        t_first: float,
        t_last: float,
        requested: float | None,
        window_s: float | None = None,
    ):
        window = trailing_window(np.array([t_first, t_last]), window_s)
        if requested is not None and not math.isfinite(requested):
            raise ValueError(f"requested bit speed must be finite, got {requested!r}")
        self.t_first = t_first
        self.window = window
        self.window_start = t_last - window - EDGE_TOLERANCE_S
        self.requested = requested if requested is not None and requested > 0.0 else None
        self.count = 0
        self.total = 0.0
        self.stuck_in_window = 0
        self.z_min, self.z_max = math.inf, -math.inf
        self.y_min, self.y_max = math.inf, -math.inf
        self.peak_torque = 0.0
        self.stuck_s = 0.0
        self.t_previous: float | None = None
        self.settle: float | None = 0.0
        self.settle_pending = False  # the last sample seen was outside the band

    def add(self, t: np.ndarray, z: np.ndarray, y: np.ndarray, torque: np.ndarray) -> None:
        if t.size == 0:
            return
        keep = t >= self.window_start
        zw, yw = z[keep], y[keep]
        if zw.size:
            self.count += zw.size
            self.total += float(np.sum(zw))
            self.stuck_in_window += int(np.count_nonzero(np.abs(zw) <= STICK_SPEED_RAD_S))
            self.z_min = min(self.z_min, float(np.min(zw)))
            self.z_max = max(self.z_max, float(np.max(zw)))
            self.y_min = min(self.y_min, float(np.min(yw)))
            self.y_max = max(self.y_max, float(np.max(yw)))
        self.peak_torque = max(self.peak_torque, float(np.max(np.abs(torque))))
        previous = t[0] if self.t_previous is None else self.t_previous
        dt = np.diff(t, prepend=previous)
        self.stuck_s += float(np.sum(dt[np.abs(z) <= STICK_SPEED_RAD_S]))
        if self.requested is not None:
            self._settling(t, z)
        self.t_previous = float(t[-1])

    def _settling(self, t: np.ndarray, z: np.ndarray) -> None:
        assert self.requested is not None
        outside = np.flatnonzero(np.abs(z - self.requested) > SETTLE_BAND * self.requested)
        if self.settle_pending:
            self.settle = float(t[0] - self.t_first)  # the sample after the last outside
            self.settle_pending = False
        if outside.size:
            if outside[-1] == t.size - 1:
                self.settle_pending = True
            else:
                self.settle = float(t[outside[-1] + 1] - self.t_first)

    def result(self) -> dict[str, Any]:
        if self.count == 0:
            raise ValueError("cannot summarise an empty run")
        mean = self.total / self.count
        stick_fraction = self.stuck_in_window / self.count
        metrics: dict[str, Any] = {
            "stick_fraction": stick_fraction,
            "bit_speed_min": self.z_min,
            "bit_speed_max": self.z_max,
            "bit_speed_mean": mean,
            "ssi": (self.z_max - self.z_min) / (2.0 * mean) if mean > 0.0 else None,
            "axial_p2p": self.y_max - self.y_min,
            "stick_slip": stick_fraction >= STICK_SLIP_MIN_FRACTION,
            "window_s": self.window,
        }
        if self.requested is not None:
            metrics.update(
                bit_speed_error=mean / self.requested - 1.0,
                peak_surface_torque=self.peak_torque,
                settle_s=None if self.settle_pending else self.settle,
                stuck_s=self.stuck_s,
            )
        return metrics
