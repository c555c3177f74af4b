"""Matplotlib figures of runs: a trace dashboard and the paper's figures 2-7."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hil.studies.simulate import Signals

SIGNALS = {
    "bit_speed": ("bit speed z(t) [rad/s]", "bit_speed"),
    "torque_on_bit": ("torque on bit T [N m]", "torque_on_bit"),
    "axial_y": ("axial y = Y - ROP t [m]", "axial_y"),
}


def save_figure(fig: Any, path: Path) -> None:
    """Lay out, write (creating the folder) and release a figure."""
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trace(trace: Signals, path: Path, title: str) -> None:
    """Bit and top-drive speed, torque on bit and axial y of one run."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    axes[0].plot(trace.t, trace.top_drive_speed, lw=0.8, color="tab:gray", label="top drive Omega")
    axes[0].plot(trace.t, trace.bit_speed, lw=0.9, label="bit z")
    axes[0].set_ylabel("speed [rad/s]")
    axes[0].legend(loc="upper right")
    axes[1].plot(trace.t, trace.torque_on_bit, lw=0.9, color="tab:red")
    axes[1].set_ylabel("torque on bit [N m]")
    axes[2].plot(trace.t, trace.axial_y, lw=0.9, color="tab:green")
    axes[2].set_ylabel("axial y [m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    save_figure(fig, path)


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
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    save_figure(fig, path)
