"""Batch runs for sweeps: many in-process scenarios, one metrics row each."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace
from typing import Any

from hil.engines.simulate import Case, simulate
from hil.evaluation.metrics import summarize
from rigkit.well import Well


def sweep(well: Well, cases: Iterable[Case]) -> list[dict[str, Any]]:
    """Run every scenario and return its parameters beside its metrics."""
    rows = []
    for case in cases:
        trace = simulate(well, case)
        row: dict[str, Any] = {
            "omega0": case.omega0,
            "controller": case.controller,
            "setpoint": case.requested,
            **case.tuning,
            "disturbance": case.disturbance,
            "seed": case.seed,
        }
        row.update(summarize(trace.t, trace.bit_speed, trace.axial_y))
        rows.append(row)
    return rows


def case_grid(base: Case, omega0_values: Iterable[float]) -> list[Case]:
    """Copies of ``base`` at each engagement speed."""
    return [replace(base, omega0=w) for w in omega0_values]
