"""A run's sampled signals, one entry per plant step, whichever engine or service made them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant_emulator import kernel
from plant_emulator.stepper import TRACE_COLUMNS


@dataclass(frozen=True)
class Signals:
    """Sampled signals of a run, one entry per plant step (t = 0 included)."""

    t: np.ndarray
    bit_speed: np.ndarray
    top_drive_speed: np.ndarray
    torque_on_bit: np.ndarray
    axial_y: np.ndarray
    surface_speed: np.ndarray
    surface_torque: np.ndarray
    stuck: np.ndarray

    def columns(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in TRACE_COLUMNS}


def signals_from_records(records: dict[str, np.ndarray]) -> Signals:
    """A plant emulator's records as signals (its stuck bit is exactly 0)."""
    stuck = records["bit_speed"] == 0.0
    return Signals(**{name: records[name] for name in TRACE_COLUMNS}, stuck=stuck)


def signals_from_rows(step: float, rows: np.ndarray) -> Signals:
    return Signals(
        t=np.arange(rows.shape[0]) * step,
        bit_speed=rows[:, kernel.O_Z],
        top_drive_speed=rows[:, kernel.O_OMEGA],
        torque_on_bit=rows[:, kernel.O_TOB],
        axial_y=rows[:, kernel.O_Y],
        surface_speed=rows[:, kernel.O_SURF_SPEED],
        surface_torque=rows[:, kernel.O_SURF_TORQUE],
        stuck=rows[:, kernel.O_STUCK] > 0.5,
    )
