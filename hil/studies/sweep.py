"""Batch runs for sweeps: many in-process scenarios, one metrics row each."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import asdict
from typing import Any

from controller.well import Well
from hil.studies.metrics import summarize
from hil.studies.simulate import Scenario, simulate


def sweep(well: Well, scenarios: Iterable[Scenario]) -> list[dict[str, Any]]:
    """Run every scenario and return its parameters beside its metrics."""
    rows = []
    for scenario in scenarios:
        trace = simulate(well, scenario)
        row: dict[str, Any] = {
            "omega0": scenario.omega0,
            "controller": scenario.controller,
            "k0": scenario.gains.k0,
            "k1": scenario.gains.k1,
            "disturbance": scenario.disturbance,
            "seed": scenario.seed,
        }
        row.update(summarize(trace.t, trace.bit_speed, trace.axial_y))
        rows.append(row)
    return rows


def scenario_grid(base: Scenario, omega0_values: Iterable[float]) -> list[Scenario]:
    """Copies of ``base`` at each setpoint."""
    fields = asdict(base)
    fields.pop("omega0")
    gains = base.gains
    fields.pop("gains")
    return [Scenario(omega0=w, gains=gains, **fields) for w in omega0_values]
