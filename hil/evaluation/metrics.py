"""Drilling metrics of a run, over a trailing window (the last half unless told otherwise).

* ``stick_fraction``: share of samples with |z| <= ``STICK_SPEED_RAD_S`` (the kernel's
  stuck bit is exactly 0; the threshold also serves measured, quantised speeds);
* ``ssi``: stick-slip severity (max z - min z) / (2 mean z), the usual field index
  (``None`` when the mean bit speed is not positive: a stalled bit has no severity);
* ``axial_p2p``: peak-to-peak of the axial variable y = Y - ROP t of (9), in metres;
* ``stick_slip``: the bit stuck for at least ``STICK_SLIP_MIN_FRACTION`` of the window.

Against the request z_ref in force (:func:`tracking`; one value, or one a sample when the
driller changed it during the run), over the whole run from engagement:

* ``bit_speed_error``: mean z / mean z_ref - 1 over the window, signed (a fraction; the
  request's mean is its time-weighted value, the samples being evenly spaced);
* ``peak_surface_torque``: max |S| [N m], the torque the top drive and the pipe carry;
* ``settle_s``: the instant after which z stays within ``SETTLE_BAND`` (5 %) of the
  z_ref in force to the end (0 if it always was; None if the last sample is outside);
* ``stuck_s``: the time the bit spends stuck (|z| <= ``STICK_SPEED_RAD_S``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

STICK_SPEED_RAD_S = 0.1
STICK_SLIP_MIN_FRACTION = 0.01
SETTLE_BAND = 0.05
TRACKING_KEYS = ("bit_speed_error", "peak_surface_torque", "settle_s", "stuck_s")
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


def trailing_window(t: np.ndarray, window_s: float | None) -> float:
    """The metrics window [s]: ``window_s``, or the last half of the run when None."""
    if t.size == 0:
        raise ValueError("cannot summarise an empty run")
    span = float(t[-1] - t[0])
    window = 0.5 * span if window_s is None else float(window_s)
    if not (math.isfinite(window) and 0.0 < window <= span + 1e-12):
        raise ValueError(f"window must lie in (0, {span:g}] s, got {window_s!r}")
    return window


EDGE_TOLERANCE_S = 1e-5  # a sample this close to the window's start is in it


def in_window(t: np.ndarray, window: float) -> np.ndarray:
    """The samples of the last ``window`` seconds; one at the edge is in, whichever time
    base (a run's clock from 0, or a trace's from its epoch) rounded it."""
    return t >= t[-1] - window - EDGE_TOLERANCE_S


def summarize(
    t: np.ndarray, bit_speed: np.ndarray, axial_y: np.ndarray, window_s: float | None = None
) -> dict[str, float | bool | None]:
    """Metrics over the last ``window_s`` seconds (default: the last half of the run)."""
    window = trailing_window(t, window_s)
    keep = in_window(t, window)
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


def tracking(
    t: np.ndarray,
    bit_speed: np.ndarray,
    surface_torque: np.ndarray,
    requested: float | np.ndarray,
    window_s: float | None = None,
) -> dict[str, float | None]:
    """How the run met the request ``requested`` (> 0: one value, or the value in force at
    each sample); see the module docstring."""
    request = np.broadcast_to(np.asarray(requested, dtype=float), bit_speed.shape)
    if not (np.all(np.isfinite(request)) and np.all(request > 0.0)):
        raise ValueError(f"requested bit speed must be > 0, got {requested!r}")
    keep = in_window(t, trailing_window(t, window_s))
    outside = np.flatnonzero(np.abs(bit_speed - request) > SETTLE_BAND * request)
    if outside.size == 0:
        settle: float | None = 0.0
    elif outside[-1] == t.size - 1:
        settle = None
    else:
        settle = float(t[outside[-1] + 1] - t[0])
    dt = np.diff(t, prepend=t[0])
    return {
        "bit_speed_error": float(np.mean(bit_speed[keep]) / np.mean(request[keep]) - 1.0),
        "peak_surface_torque": float(np.max(np.abs(surface_torque))),
        "settle_s": settle,
        "stuck_s": float(np.sum(dt[np.abs(bit_speed) <= STICK_SPEED_RAD_S])),
    }


def request_in_force(
    t: np.ndarray, request_t: np.ndarray, request: np.ndarray, initial: float
) -> np.ndarray:
    """The request at each instant of ``t``: the last one set at or before it in the
    controller's (request_t, request), ``initial`` before the first."""
    if request_t.size == 0:
        return np.full(t.shape, float(initial))
    index = np.searchsorted(request_t, t, side="right") - 1
    return np.where(index >= 0, request[np.clip(index, 0, None)], float(initial))


def run_metrics(
    t: np.ndarray,
    bit_speed: np.ndarray,
    axial_y: np.ndarray,
    surface_torque: np.ndarray,
    requested: float | np.ndarray | None,
    window_s: float | None = None,
) -> dict[str, Any]:
    """:func:`summarize`, and :func:`tracking` when a positive bit speed was requested
    (one value, or the value in force at each sample)."""
    metrics: dict[str, Any] = dict(summarize(t, bit_speed, axial_y, window_s))
    if requested is not None and np.all(np.asarray(requested) > 0.0):
        metrics.update(tracking(t, bit_speed, surface_torque, requested, window_s))
    return metrics


SENSING_KEYS = ("sensing", "mwd_profile", "mwd_clock_offset_estimate_s")


def drawworks_summary(controller: dict[str, Any], plant: dict[str, Any]) -> dict[str, Any]:
    """The weight on bit over the run (time-weighted, the plant's: the well's constant
    without a drawworks), the ROP it gave, and the stick-slip floor the controller showed
    last."""
    drawworks = plant.get("drawworks") or {}
    return {
        "stick_slip_floor_rad_s": controller.get("stick_slip_floor_rad_s"),
        "wob_mean_n": drawworks.get("wob_mean_n"),
        "wob_min_n": drawworks.get("wob_min_n"),
        "rop_mean_m_s": drawworks.get("rop_mean_m_s"),
    }


def sensing_summary(controller: dict[str, Any], plant: dict[str, Any]) -> dict[str, Any]:
    """Where the run's bit speed came from, from the services' statistics: the sensing
    mode, the MWD profile and the tool clock's offset estimate [s] (None: no MWD data)."""
    clock = controller.get("tool_clock") or {}
    heard = bool(clock.get("replies")) or bool(controller.get("accepted"))
    return {
        "sensing": controller.get("sensing"),
        "mwd_profile": plant.get("mwd_profile"),
        "mwd_clock_offset_estimate_s": clock.get("offset_estimate_s") if heard else None,
        "mwd_clock_method": clock.get("method"),
        "mwd_clock_reliable": clock.get("reliable") if heard else None,
    }
