"""A run of any length in bounded memory: the metrics on every plant step, streamed, and
(when asked for) its signals kept at a stride that holds at most ``MAX_KEPT_ROWS`` rows,
for a CSV or a plot."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.engines.simulate import EngineOptions, simulate_blocks
from hil.evaluation.running_metrics import RunningMetrics
from hil.evaluation.signals import Signals, signals_from_rows
from hil.scenarios.scenario import Scenario
from plant_emulator import kernel

MAX_KEPT_ROWS = 500_000  # about 32 MB of signals: every step of 8 minutes, or 1 in 8 of an hour


def streamed_run(
    scenario: Scenario,
    window_s: float | None,
    keep_signals: bool,
    options: EngineOptions | None = None,
) -> tuple[dict[str, Any], Signals | None, int]:
    """The run's metrics (as :func:`~hil.evaluation.metrics.run_metrics` gives them on every
    step), its signals at a stride when ``keep_signals``, and that stride (1: every step)."""
    step, blocks = simulate_blocks(scenario, options)
    n_rows = math.ceil(scenario.duration_s / step) + 1
    metrics = RunningMetrics(0.0, (n_rows - 1) * step, scenario.setpoint, window_s)
    stride = max(1, math.ceil(n_rows / MAX_KEPT_ROWS)) if keep_signals else 1
    kept: list[np.ndarray] = []
    offset = 0
    for block in blocks:
        index = offset + np.arange(block.shape[0])
        t = index * step
        metrics.add(t, block[:, kernel.O_Z], block[:, kernel.O_Y], block[:, kernel.O_SURF_TORQUE])
        if keep_signals:
            kept.append(np.column_stack([t, block])[index % stride == 0])
        offset += block.shape[0]
    signals = None
    if keep_signals:
        table = np.vstack(kept)
        signals = signals_from_rows(step * stride, table[:, 1:])
    return metrics.result(), signals, stride
