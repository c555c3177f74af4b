"""Drilling metrics of a run, over a trailing window (the last half unless told otherwise).

* ``stick_fraction``: share of samples with |z| <= ``STICK_SPEED_RAD_S`` (the kernel's
  stuck bit is exactly 0; the threshold also serves measured, quantised speeds);
* ``ssi``: stick-slip severity (max z - min z) / (2 mean z), the usual field index
  (``None`` when the mean bit speed is not positive: a stalled bit has no severity);
* ``axial_p2p``: peak-to-peak of the axial variable y = Y - ROP t of (9), in metres;
* ``stick_slip``: the bit stuck for at least ``STICK_SLIP_MIN_FRACTION`` of the window.
"""

from __future__ import annotations

import math

import numpy as np

STICK_SPEED_RAD_S = 0.1
STICK_SLIP_MIN_FRACTION = 0.01
METRIC_KEYS = (
    "stick_fraction",
    "bit_speed_min",
    "bit_speed_max",
    "bit_speed_mean",
    "ssi",
    "axial_p2p",
    "stick_slip",
    "window_s",
)


def summarize(
    t: np.ndarray, bit_speed: np.ndarray, axial_y: np.ndarray, window_s: float | None = None
) -> dict[str, float | bool | None]:
    """Metrics over the last ``window_s`` seconds (default: the last half of the run)."""
    if t.size == 0:
        raise ValueError("cannot summarise an empty run")
    span = float(t[-1] - t[0])
    window = 0.5 * span if window_s is None else float(window_s)
    if not (math.isfinite(window) and 0.0 < window <= span + 1e-12):
        raise ValueError(f"window must lie in (0, {span:g}] s, got {window_s!r}")
    keep = t >= t[-1] - window
    z = bit_speed[keep]
    y = axial_y[keep]
    mean = float(np.mean(z))
    stick_fraction = float(np.mean(np.abs(z) <= STICK_SPEED_RAD_S))
    ssi = float((np.max(z) - np.min(z)) / (2.0 * mean)) if mean > 0.0 else None
    return {
        "stick_fraction": stick_fraction,
        "bit_speed_min": float(np.min(z)),
        "bit_speed_max": float(np.max(z)),
        "bit_speed_mean": mean,
        "ssi": ssi,
        "axial_p2p": float(np.ptp(y)),
        "stick_slip": stick_fraction >= STICK_SLIP_MIN_FRACTION,
        "window_s": window,
    }
