"""Figures of a calibration (matplotlib): the log and its replay overlaid, the torque-speed
loops, the period histogram and the friction curve with the held-out points."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hil.plots.runs import save_figure

if TYPE_CHECKING:
    from hil.calibration.calibrate import Calibration
    from hil.calibration.cleaning import CleanLog

LOG_STYLE: dict[str, Any] = {"color": "tab:blue", "lw": 0.9, "label": "log"}
REPLAY_STYLE: dict[str, Any] = {"color": "tab:orange", "lw": 0.9, "label": "replay"}
MAX_POINTS = 4000


def overlay(
    log: CleanLog, replay: CleanLog, window: tuple[float, float], path: Path, title: str
) -> None:
    """Bit speed and torque on bit of the log and the replay over ``window``."""
    inside = log.log.within(window)
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for ax, channel, label in (
        (axes[0], "bit_speed", "bit speed [rad/s]"),
        (axes[1], "torque_on_bit", "torque on bit [N m]"),
    ):
        if channel not in log.filtered:
            continue
        ax.plot(log.t[inside], log.filtered[channel][inside], **LOG_STYLE)
        ax.plot(replay.t[inside], replay.filtered[channel][inside], **REPLAY_STYLE)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for start, end in log.stalls:
        if end > window[0] and start < window[1]:
            for ax in axes:
                ax.axvspan(max(start, window[0]), min(end, window[1]), color="0.85", zorder=0)
    axes[1].set_xlim(*window)
    axes[0].legend(loc="upper right")
    axes[0].set_title(title)
    axes[1].set_xlabel("time [s] (grey: stalls, excluded)")
    save_figure(fig, path)


def loops(log: CleanLog, replay: CleanLog, window: tuple[float, float], path: Path) -> None:
    """Torque on bit against bit speed: the stick-slip loop of the log and of the replay."""
    fig, ax = plt.subplots(figsize=(6, 5))
    for cleaned, style in ((log, LOG_STYLE), (replay, REPLAY_STYLE)):
        use = cleaned.usable(window)
        ax.plot(
            cleaned.filtered["bit_speed"][use],
            cleaned.filtered["torque_on_bit"][use],
            alpha=0.7,
            **style,
        )
    ax.set_xlabel("bit speed [rad/s]")
    ax.set_ylabel("torque on bit [N m]")
    ax.set_title("Torque-speed loops")
    ax.grid(alpha=0.3)
    ax.legend()
    save_figure(fig, path)


def period_histogram(log_periods: np.ndarray, replay_periods: np.ndarray, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4))
    both = np.concatenate([log_periods, replay_periods])
    if both.size:
        bins = list(np.linspace(both.min() * 0.95, both.max() * 1.05, 20))
        ax.hist(
            log_periods,
            bins=bins,
            alpha=0.6,
            color="tab:blue",
            label=f"log ({log_periods.size} cycles)",
        )
        ax.hist(
            replay_periods,
            bins=bins,
            alpha=0.6,
            color="tab:orange",
            label=f"replay ({replay_periods.size})",
        )
        ax.legend()
    ax.set_xlabel("stick-slip period [s]")
    ax.set_ylabel("cycles")
    ax.set_title("Cycle periods")
    save_figure(fig, path)


def friction_curve(calibration: Calibration, path: Path) -> None:
    """The identified mu(z) of (5) over the measured T / (W R) of the fit and held-out
    slip samples."""
    from hil.calibration.friction_fit import slip_samples

    fit = calibration.friction
    assert fit is not None
    cleaned = calibration.cleaned
    z = cleaned.raw["bit_speed"]
    wob = (
        cleaned.raw["wob"]
        if fit.scaled_by_wob
        else np.full(z.size, calibration.request.prior.weight_on_bit_n)
    )
    mu = (cleaned.raw["torque_on_bit"] - fit.law.viscous_n_m_s * z) / (wob * fit.law.bit_radius_m)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    windows = [("fit", calibration.fit_window, "tab:blue")]
    if calibration.holdout_window is not None:
        windows.append(("held out", calibration.holdout_window, "tab:green"))
    top = 1.0
    for label, window, color in windows:
        index = np.flatnonzero(slip_samples(cleaned, window))
        index = index[:: max(1, index.size // MAX_POINTS)]
        ax.plot(
            z[index], mu[index], ".", ms=2, color=color, alpha=0.5, label=f"{label} (slip samples)"
        )
        if index.size:
            top = max(top, float(z[index].max()))
    speeds = np.linspace(0.0, top, 200)[1:]
    law = fit.law
    curve = law.mu_coulomb + (law.mu_static - law.mu_coulomb) * np.exp(
        -law.decay_per_rad_s * speeds
    )
    ax.plot(speeds, curve, color="black", lw=1.5, label="identified mu_b(z) of (5)")
    ax.set_xlabel("bit speed [rad/s]")
    ax.set_ylabel("(T - c_b z) / (W R_b)")
    ax.set_title("Bit friction")
    ax.grid(alpha=0.3)
    ax.legend()
    save_figure(fig, path)
