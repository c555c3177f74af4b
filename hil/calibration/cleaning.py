"""Cleaning a drilling log before anything is fitted to it.

In order, each step reported:

1. **Glitches**: a sample further from its channel's running median (a window of
   ``GLITCH_WINDOW_S``, at least 41 samples) than ``GLITCH_FACTOR`` times the
   ``GLITCH_QUANTILE``-th percentile of all samples' distances from it (a smooth channel's
   curvature sets that distance, not a glitch: up to a quarter of the samples may be
   glitches) and than ``GLITCH_SHARE`` of its range, or not a number, is masked and bridged by
   linear interpolation from its good neighbours (a Hampel filter, run again on the bridged
   channel until it finds nothing new).
2. **One zero-phase filter** for every channel: a 4th-order Butterworth low-pass run forwards
   and backwards (:func:`scipy.signal.sosfiltfilt`), so that the channels keep their mutual
   timing and any linear relation between them, the string's equation of motion included.
3. **Stick and slip**: the bit is stuck while its filtered speed is below ``STICK_SHARE`` of
   its 99th percentile (and at least ``MIN_STICK_RAD_S``).
4. **Stalls**: a stuck phase over ``STALL_S`` that is no stick of the cycle: longer than
   ``STALL_RATIO`` of the median stick, or the string's top still or turning back for over
   ``TOP_STOPPED_S`` of it (the motor stopped): excluded from every fit and statistic, with
   ``STALL_MARGIN_S`` before and ``RECOVERY_S`` after.
5. **The steady window**: the log after its first ``STEADY_SHARE`` (at most ``STEADY_MAX_S``),
   the start-up a log may hold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hil.calibration.channels import LogError
from hil.calibration.drill_log import DrillLog

GLITCH_WINDOW_S = 0.02
GLITCH_MIN_SAMPLES = 41
GLITCH_QUANTILE = 75.0  # of the samples' distances from the running median
GLITCH_FACTOR = 4.0
GLITCH_PASSES = 4
GLITCH_SHARE = 0.05
STICK_SHARE = 0.05
MIN_STICK_RAD_S = 0.05
STALL_S = 1.0
STALL_RATIO = 1.75
TOP_STOPPED_S = 0.5
STALL_MARGIN_S = 0.5
RECOVERY_S = 2.0
STEADY_SHARE = 0.1
STEADY_MAX_S = 5.0
DEFAULT_CUTOFF_HZ = 20.0


@dataclass
class CleanLog:
    """The log after :func:`clean`: deglitched (``raw``), filtered, and its phases."""

    log: DrillLog
    cutoff_hz: float
    raw: dict[str, np.ndarray]
    filtered: dict[str, np.ndarray]
    glitches: dict[str, np.ndarray]
    stuck: np.ndarray
    stalls: list[tuple[float, float]]
    excluded: np.ndarray
    steady_from_s: float
    stick_threshold_rad_s: float
    steps: list[str] = field(default_factory=list)

    @property
    def t(self) -> np.ndarray:
        return self.log.t

    @property
    def glitch_fraction(self) -> float:
        """The share of samples with a glitch in any channel."""
        hit = np.zeros(self.t.size, dtype=bool)
        for mask in self.glitches.values():
            hit |= mask
        return float(hit.mean())

    def usable(self, window: tuple[float, float]) -> np.ndarray:
        """Samples of ``window`` in the steady log and outside every stall."""
        return self.log.within(window) & (self.t >= self.steady_from_s) & ~self.excluded


def find_glitches(values: np.ndarray, window: int) -> np.ndarray:
    """The Hampel mask: far from the running median, or not finite; run again on the
    bridged channel until it finds nothing new (dense bursts pull a median the first
    time), at most ``GLITCH_PASSES`` times."""
    from scipy.ndimage import median_filter

    bad = ~np.isfinite(values)
    if bad.all():
        return bad
    for _ in range(GLITCH_PASSES):
        filled = bridge(values, bad)
        median = median_filter(filled, size=window, mode="nearest")
        residual = np.abs(filled - median)
        spread = float(np.percentile(residual[~bad], GLITCH_QUANTILE))
        kept = filled[~bad]
        span = np.percentile(kept, 99.5) - np.percentile(kept, 0.5)
        limit = max(GLITCH_FACTOR * spread, GLITCH_SHARE * span, 1e-12)
        found = bad | (residual > limit)
        if not (found & ~bad).any():
            break
        bad = found
    return bad


def bridge(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``values`` with the masked samples interpolated from their good neighbours."""
    if not mask.any():
        return values.copy()
    good = np.flatnonzero(~mask)
    out = values.copy()
    out[mask] = np.interp(np.flatnonzero(mask), good, values[good])
    return out


def lowpass(values: dict[str, np.ndarray], fs: float, cutoff_hz: float) -> dict[str, np.ndarray]:
    from scipy.signal import butter, sosfiltfilt

    cutoff = min(cutoff_hz, 0.4 * fs)
    sos = butter(4, cutoff, fs=fs, output="sos")
    return {c: sosfiltfilt(sos, v) for c, v in values.items()}


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The [start, stop) index ranges where ``mask`` holds."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def find_stalls(
    t: np.ndarray, stuck: np.ndarray, surface_speed: np.ndarray | None, threshold: float
) -> list[tuple[float, float]]:
    """Stuck phases over ``STALL_S`` that are no stick of the cycle: longer than
    ``STALL_RATIO`` of the median stick, or with the string's top still or turning back for
    over ``TOP_STOPPED_S`` (the motor stopped)."""
    sticks = runs(stuck)
    durations = np.array([t[b - 1] - t[a] for a, b in sticks])
    if not durations.size:
        return []
    typical = float(np.median(durations))
    stalls = []
    for (a, b), duration in zip(sticks, durations, strict=True):
        if duration <= STALL_S:
            continue
        is_stall = duration > STALL_RATIO * typical
        if surface_speed is not None and not is_stall:
            stopped = runs(surface_speed[a:b] < threshold)
            is_stall = any(t[a + y - 1] - t[a + x] > TOP_STOPPED_S for x, y in stopped)
        if is_stall:
            stalls.append((float(t[a]), float(t[b - 1])))
    return stalls


def clean(log: DrillLog, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> CleanLog:
    """Deglitch, filter and split ``log`` (the module's steps, in order)."""
    if "bit_speed" not in log.channels and "surface_speed" not in log.channels:
        raise LogError(f"{log.source}: the log has neither a bit speed nor a surface speed")
    fs = log.rate_hz
    window = max(GLITCH_MIN_SAMPLES, round(GLITCH_WINDOW_S * fs) | 1)
    glitches = {c: find_glitches(v, window) for c, v in log.channels.items()}
    for channel, mask in glitches.items():
        if mask.mean() > 0.5:
            raise LogError(f"{channel}: {100 * mask.mean():.0f} % of its samples are glitches")
    raw = {c: bridge(v, glitches[c]) for c, v in log.channels.items()}
    filtered = lowpass(raw, fs, cutoff_hz)
    speed = filtered.get("bit_speed")
    if speed is None:
        speed = filtered["surface_speed"]
    threshold = max(STICK_SHARE * float(np.percentile(np.abs(speed), 99)), MIN_STICK_RAD_S)
    stuck = speed < threshold
    top = filtered.get("surface_speed") if "bit_speed" in filtered else None
    stalls = find_stalls(log.t, stuck, top, threshold)
    excluded = np.zeros(log.t.size, dtype=bool)
    for start, end in stalls:
        excluded |= (log.t >= start - STALL_MARGIN_S) & (log.t <= end + RECOVERY_S)
    t0, t1 = log.span
    steady_from = t0 + min(STEADY_SHARE * (t1 - t0), STEADY_MAX_S)
    cleaned = CleanLog(
        log,
        min(cutoff_hz, 0.4 * fs),
        raw,
        filtered,
        glitches,
        stuck,
        stalls,
        excluded,
        steady_from,
        threshold,
    )
    cleaned.steps = [
        "glitches: "
        + ", ".join(f"{c} {100 * m.mean():.1f} %" for c, m in glitches.items())
        + " of samples masked and bridged",
        f"filter: zero-phase Butterworth (4th order) at {cleaned.cutoff_hz:g} Hz on every channel",
        f"stick/slip: stuck below {threshold:.3g} rad/s; stuck {100 * stuck.mean():.1f} % "
        "of the log",
        f"stalls: {len(stalls)} found (stuck over {STALL_S:g} s, not a stick of the "
        "cycle), excluded",
        f"steady window: from {steady_from:.3g} s",
    ]
    return cleaned
