"""The stick-slip cycle statistics a log and its replay are compared on.

Over the usable samples of a window (steady, outside stalls):

- ``period_s``: the mean time between consecutive stick onsets (slip to stick) with no
  excluded sample between them; a log with fewer than two cycles takes the period of its
  bit speed's strongest spectral line (Welch) instead, and says so in ``period_method``;
- ``peak_bit_speed_rad_s``: the mean over those cycles of each cycle's highest (filtered)
  bit speed; without cycles, the 99th percentile;
- ``mean_bit_speed_rad_s`` and ``stick_fraction`` over the usable samples;
- ``torque_mean_n_m`` and ``torque_spread_n_m`` (standard deviation) of the torque on bit,
  or of the surface torque when the log has no downhole torque.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from hil.calibration.cleaning import CleanLog

STAT_KEYS = ("period_s", "peak_bit_speed_rad_s", "mean_bit_speed_rad_s", "stick_fraction")
COMPARED = (*STAT_KEYS, "torque_mean_n_m", "torque_spread_n_m")  # log against replay


def _cycle_bounds(stuck: np.ndarray, usable: np.ndarray) -> list[tuple[int, int]]:
    onsets = np.flatnonzero(stuck[1:] & ~stuck[:-1] & usable[1:] & usable[:-1]) + 1
    bad_before = np.cumsum(~usable)
    return [
        (int(a), int(b)) for a, b in itertools.pairwise(onsets) if bad_before[b] == bad_before[a]
    ]


def cycle_periods(cleaned: CleanLog, window: tuple[float, float]) -> np.ndarray:
    """The duration of each whole cycle of ``window`` [s]."""
    t = cleaned.t
    return np.array([t[b] - t[a] for a, b in _cycle_bounds(cleaned.stuck, cleaned.usable(window))])


def _spectral_period(t: np.ndarray, speed: np.ndarray) -> float | None:
    from scipy.signal import welch

    if speed.size < 64:
        return None
    fs = 1.0 / float(np.median(np.diff(t)))
    f, power = welch(speed - speed.mean(), fs=fs, nperseg=min(speed.size, int(fs * 20)))
    if f.size < 2 or power[1:].max() <= 0.0:
        return None
    return float(1.0 / f[1 + int(np.argmax(power[1:]))])


def cycle_stats(cleaned: CleanLog, window: tuple[float, float]) -> dict[str, Any]:
    """The statistics of the module's docstring over ``window`` [s]."""
    usable = cleaned.usable(window)
    if usable.sum() < 10:
        raise ValueError("no usable sample in the window")
    speed = cleaned.filtered["bit_speed"]
    stuck = cleaned.stuck
    t = cleaned.t
    cycles = _cycle_bounds(stuck, usable)
    out: dict[str, Any] = {}
    if len(cycles) >= 2:
        out["period_s"] = float(np.mean([t[b] - t[a] for a, b in cycles]))
        out["peak_bit_speed_rad_s"] = float(np.mean([speed[a:b].max() for a, b in cycles]))
        out["period_method"] = "stick onsets"
    else:
        out["period_s"] = _spectral_period(t[usable], speed[usable])
        out["peak_bit_speed_rad_s"] = float(np.percentile(speed[usable], 99))
        out["period_method"] = "spectral line"
    out["mean_bit_speed_rad_s"] = float(np.mean(cleaned.raw["bit_speed"][usable]))
    out["stick_fraction"] = float(np.mean(stuck[usable]))
    out["cycles"] = len(cycles)
    torque = cleaned.raw.get("torque_on_bit", cleaned.raw.get("surface_torque"))
    if torque is not None:
        out["torque_mean_n_m"] = float(np.mean(torque[usable]))
        out["torque_spread_n_m"] = float(np.std(torque[usable]))
    return out


def relative_errors(replay: dict[str, Any], log: dict[str, Any]) -> dict[str, float | None]:
    """(replay - log) / log for each statistic both have; the stick fraction's as a
    difference of shares."""
    out: dict[str, float | None] = {}
    for key in COMPARED:
        a, b = replay.get(key), log.get(key)
        if a is None or b is None:
            out[key] = None
        elif key == "stick_fraction":
            out[key] = float(a - b)
        else:
            out[key] = float((a - b) / b) if b != 0.0 else None
    return out
