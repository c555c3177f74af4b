"""Replaying a well beside a log: the emulator's drillstring driven as the log's rig was.

The drillstring (3)-(5) and (9) engages at the log's first instant and turns open loop:
the motor speed held at ``omega0`` (``drive = "mean"``: the run ``stickslip simulate
--well W --omega0 OMEGA0`` gives, sample for sample, when the WOB is the well's), or the
motor speed the log's surface channels imply, Omega = v + S / c_a, from the top's boundary
condition (2) (``drive = "log"``); the WOB the log recorded, when it has one and ``wob`` is
on, enters the friction (4)-(5) every ``WOB_UPDATE_S``.  The replay is sampled at the log's
instants and cleaned and measured as the log is.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.calibration.cleaning import CleanLog, clean
from hil.calibration.cycles import cycle_stats
from hil.calibration.drill_log import DrillLog
from plant_emulator import kernel
from plant_emulator.stepper import DrillstringStepper
from rigkit.well import Well

WOB_UPDATE_S = 0.01


def run_well(
    well: Well,
    duration_s: float,
    omega: np.ndarray | float,
    wob: np.ndarray | None = None,
    times: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The drillstring open loop for ``duration_s`` on its own grid (t from one step on).

    ``omega`` and ``wob`` are constants or values at ``times`` [s from engagement]; the WOB
    is taken every ``WOB_UPDATE_S``."""
    stepper = DrillstringStepper(well, float(np.atleast_1d(omega)[0]))
    h = stepper.grid.step
    n = math.ceil(duration_s / h)
    t = np.arange(1, n + 1) * h
    if np.ndim(omega) == 0:
        speeds = np.full(n, float(omega))
    else:
        assert times is not None
        speeds = np.interp(t, times, np.asarray(omega))
    rows = np.empty((n, kernel.N_OUT))
    if wob is None:
        stepper.run_into(speeds, np.zeros(n), rows)
        weights = np.full(n, well.weight_on_bit_n)
    else:
        assert times is not None
        per_update = max(1, round(WOB_UPDATE_S / h))
        weights = np.interp(t, times, wob)
        for start in range(0, n, per_update):
            stop = min(n, start + per_update)
            stepper.set_weight_on_bit(float(weights[start]), well.rate_of_penetration_m_s)
            weights[start:stop] = weights[start]
            rows[start:stop] = stepper.run(speeds[start:stop])
    return {
        "time": t,
        "bit_speed": rows[:, kernel.O_Z],
        "surface_speed": rows[:, kernel.O_SURF_SPEED],
        "surface_torque": rows[:, kernel.O_SURF_TORQUE],
        "torque_on_bit": rows[:, kernel.O_TOB],
        "wob": weights,
    }


def motor_speed(cleaned: CleanLog, well: Well) -> np.ndarray:
    """Omega = v + S / c_a, from the log's (filtered) surface channels (v alone without a
    surface torque: a stiff coupling's motor turns with the string's top)."""
    f = cleaned.filtered
    if "surface_torque" not in f:
        return f["surface_speed"].copy()
    return f["surface_speed"] + f["surface_torque"] / well.top_damping_n_m_s


def omega0_of(cleaned: CleanLog, well: Well, window: tuple[float, float]) -> float:
    """The motor speed of the log: the mean of v + S / c_a over ``window`` when it has the
    surface channels, else the speed that holds its mean bit speed steadily, z + T(z) / c_a."""
    from rigkit.well import sliding_bit_torque

    usable = cleaned.usable(window)
    if "surface_speed" in cleaned.filtered:
        return float(np.mean(motor_speed(cleaned, well)[usable]))
    mean = float(np.mean(cleaned.raw["bit_speed"][usable]))
    return mean + float(sliding_bit_torque(well, mean)) / well.top_damping_n_m_s


def replay_log(
    cleaned: CleanLog, well: Well, omega0: float, drive: str = "mean", replay_wob: bool = True
) -> DrillLog:
    """The replay at the log's instants, as a log."""
    log = cleaned.log
    t0, t1 = log.span
    since = log.t - t0
    omega: np.ndarray | float = omega0 if drive == "mean" else motor_speed(cleaned, well)
    wob = cleaned.raw["wob"] if replay_wob and "wob" in cleaned.raw else None
    signals = run_well(well, t1 - t0, omega, wob, since)
    channels = {
        c: np.interp(since, signals["time"], signals[c], left=signals[c][0])
        for c in ("bit_speed", "surface_speed", "surface_torque", "torque_on_bit", "wob")
    }
    return DrillLog(f"replay of {log.source}", log.t.copy(), channels)


def replay_stats(
    cleaned: CleanLog,
    well: Well,
    omega0: float,
    window: tuple[float, float],
    drive: str = "mean",
    replay_wob: bool = True,
) -> tuple[dict[str, Any], CleanLog]:
    """The replay's cycle statistics over ``window`` (without the samples the log's own
    statistics leave out: its stalls and their recovery), and the cleaned replay."""
    replay = clean(replay_log(cleaned, well, omega0, drive, replay_wob), cleaned.cutoff_hz)
    replay.excluded = replay.excluded | cleaned.excluded
    return cycle_stats(replay, window), replay
