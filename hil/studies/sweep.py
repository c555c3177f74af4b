"""Batch runs for sweeps: many offline scenarios, one metrics row each."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from hil.engines.simulate import EngineOptions, simulate
from hil.evaluation.metrics import summarize
from hil.scenarios.scenario import Scenario


def sweep(
    scenarios: Iterable[Scenario], options: EngineOptions | None = None
) -> list[dict[str, Any]]:
    """Run every scenario and return its parameters beside its metrics."""
    rows = []
    for scenario in scenarios:
        trace = simulate(scenario, options)
        law = scenario.controller.law
        row: dict[str, Any] = {
            "omega0": scenario.omega0,
            "controller": "none" if scenario.open_loop else law.mode,
            "setpoint": scenario.setpoint,
            **({} if scenario.open_loop else _tuning(scenario)),
            "disturbance": scenario.plant.scenario.disturbance,
            "seed": scenario.plant.scenario.seed,
        }
        row.update(summarize(trace.t, trace.bit_speed, trace.axial_y))
        rows.append(row)
    return rows


def _tuning(scenario: Scenario) -> dict[str, Any]:
    """The tuning keys the scenario gives its law."""
    law = scenario.controller.law
    given = scenario.tables.get("law", {}).get(law.mode, {})
    return {key: getattr(law.tuning, key) for key in given}


def engagement_grid(base: Scenario, omega0_values: Iterable[float]) -> list[Scenario]:
    """Copies of ``base`` engaging at each speed (the request follows unless it was set)."""
    return [
        base.with_tables({"scenario": {"omega0": float(w)}, "law": _request(base, float(w))})
        for w in omega0_values
    ]


def _request(base: Scenario, omega0: float) -> dict[str, Any]:
    return {} if "setpoint" in base.tables.get("law", {}) else {"setpoint": omega0}
