"""Matplotlib figures of runs: a trace dashboard and the paper's figures 2-7."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hil.evaluation.signals import Signals
from hil.units import SI, Units
from rigkit.trace_layout import MOTOR_LABEL, STRING_TOP_LABEL

SIGNALS = {
    "bit_speed": ("bit speed z(t) [rad/s]", "bit_speed"),
    "torque_on_bit": ("torque on bit T [N m]", "torque_on_bit"),
    "axial_y": ("axial y = Y - ROP t [m]", "axial_y"),
}


def event_room(events: Sequence[tuple[float, str]], limit: int = 15) -> float:
    """The share of the figure's height the event list needs below the axes."""
    count = min(len(events), limit) + (len(events) > limit)
    return min(0.45, 0.012 * count + (0.01 if count else 0.0))


def save_figure(fig: Any, path: Path, bottom: float = 0.0) -> None:
    """Lay out (leaving ``bottom`` of the height free), write (creating the folder) and
    release a figure."""
    fig.tight_layout(rect=(0.0, bottom, 1.0, 1.0))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def shade_stuck(ax: Any, t: np.ndarray, stuck: np.ndarray, label: bool = True) -> None:
    """Grey bands where the bit is stuck."""
    if stuck.any():
        ax.fill_between(
            t,
            0,
            1,
            where=stuck,
            transform=ax.get_xaxis_transform(),
            color="0.6",
            alpha=0.25,
            lw=0,
            label="bit stuck" if label else None,
        )


def mark_events(axes: Any, events: Sequence[tuple[float, str]], limit: int = 15) -> None:
    """A numbered dotted line at each event on every axis (the first ``limit``), and the
    numbered texts in a list beside the top axis."""
    shown = list(events)[:limit]
    for ax in axes:
        for t, _ in shown:
            ax.axvline(t, color="tab:purple", lw=0.7, ls=":", alpha=0.8)
    top = axes[0]
    for number, (t, _) in enumerate(shown, 1):
        top.annotate(
            str(number),
            xy=(t, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 2 + 7 * ((number - 1) % 3)),  # staggered: close events stay legible
            textcoords="offset points",
            ha="center",
            fontsize=6.5,
            color="tab:purple",
        )
    lines = [f"{n}. {t:.2f} s {text[:60]}" for n, (t, text) in enumerate(shown, 1)]
    if len(events) > limit:
        lines.append(f"... and {len(events) - limit} more events")
    if lines:
        axes[-1].figure.text(
            0.005, 0.005, "\n".join(lines), fontsize=6.5, color="tab:purple", va="bottom"
        )


def plain_axes(ax: Any) -> None:
    """Numbers as they are: no offset (+7.573e3) and no scientific factor."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    ax.grid(alpha=0.3)


def plot_trace(
    trace: Signals,
    path: Path,
    title: str,
    setpoint: float | None = None,
    events: Sequence[tuple[float, str]] = (),
    units: Units = SI,
) -> None:
    """Bit speed and the string top's (what a rig's encoder reads), the drive's motor
    variable Omega of (3) dashed, with the requested bit speed; torque on bit and surface
    torque; axial y; stick phases shaded, events numbered and listed; in ``units``."""
    speed, torque = units.label("speed"), units.label("torque")
    k_speed, k_torque = units.speed[1], units.torque[1]
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True)
    ax = axes[0]
    for values, style, label in (
        (trace.top_drive_speed, {"lw": 0.7, "color": "0.65", "ls": "--"}, MOTOR_LABEL),
        (trace.surface_speed, {"lw": 0.8, "color": "tab:gray"}, STRING_TOP_LABEL),
        (trace.bit_speed, {"lw": 0.9, "color": "tab:blue"}, "bit"),
    ):
        ax.plot(trace.t, values * k_speed, label=label, **style)
    if setpoint is not None:
        ax.axhline(setpoint * k_speed, color="tab:orange", ls="--", lw=1.0, label="requested bit")
    shade_stuck(ax, trace.t, trace.stuck)
    ax.set_ylabel(f"speed [{speed}]")
    ax = axes[1]
    ax.plot(trace.t, trace.torque_on_bit * k_torque, lw=0.9, color="tab:red", label="on bit")
    ax.plot(trace.t, trace.surface_torque * k_torque, lw=0.8, color="tab:brown", label="surface")
    shade_stuck(ax, trace.t, trace.stuck, label=False)
    ax.set_ylabel(f"torque [{torque}]")
    axes[2].plot(trace.t, trace.axial_y, lw=0.9, color="tab:green", label="axial y")
    shade_stuck(axes[2], trace.t, trace.stuck, label=False)
    axes[2].set_ylabel("axial y = Y - ROP t [m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        plain_axes(ax)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    mark_events(axes, list(events))
    fig.suptitle(title)
    save_figure(fig, path, bottom=event_room(events))


def plot_pair(
    left: Signals, right: Signals, signal: str, path: Path, title: str, labels: tuple[str, str]
) -> None:
    """One of the paper's figures: panel (a) and (b) side by side."""
    ylabel, attr = SIGNALS[signal]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, trace, label in zip(axes, (left, right), labels, strict=True):
        ax.plot(trace.t, getattr(trace, attr), lw=0.9)
        ax.set_title(label)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        plain_axes(ax)
    fig.suptitle(title)
    save_figure(fig, path)
