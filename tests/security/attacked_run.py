"""The run the bus attacks are made against: the product law at 8 rad/s from 10, the MWD
at 200 Hz with 30 ms of latency, the loop at 100 Hz in realtime."""

from __future__ import annotations

from hil.scenarios.scenario import Scenario, scenario_from_mapping


def attacked_scenario(name: str, duration_s: float) -> Scenario:
    return scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": duration_s},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.03},
            "loop": {"rate_hz": 100.0, "mode": "realtime"},
        },
        name,
    )
