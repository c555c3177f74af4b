"""Bounded, seeded disturbance omega(t) of (3): |omega(t)| <= W at every sample."""

from __future__ import annotations

import numpy as np


def bounded_disturbance(
    n_samples: int, step: float, amplitude: float, seed: int, correlation_time: float = 0.05
) -> np.ndarray:
    """Random piecewise-linear signal through knots drawn uniformly in [-W, W].

    Knots are ``correlation_time`` apart; linear interpolation between them keeps the
    bound.  The same (n_samples, step, amplitude, seed, correlation_time) always gives
    the same signal.
    """
    if n_samples < 0:
        raise ValueError(f"n_samples must be >= 0, got {n_samples}")
    if not (np.isfinite(amplitude) and amplitude >= 0.0):
        raise ValueError(f"disturbance amplitude must be finite and >= 0, got {amplitude!r}")
    if not (np.isfinite(correlation_time) and correlation_time > 0.0):
        raise ValueError(f"correlation_time must be > 0, got {correlation_time!r}")
    if amplitude == 0.0 or n_samples == 0:
        return np.zeros(n_samples)
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * step
    n_knots = int(np.ceil(t[-1] / correlation_time)) + 2
    knots = rng.uniform(-amplitude, amplitude, size=n_knots)
    return np.interp(t, np.arange(n_knots) * correlation_time, knots)
