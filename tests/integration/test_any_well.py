"""The product tuned from the well it is told, on any string a rig drills: stick-free and
within 1 % of the request at 5 and 10 rad/s from 500 m to 6 km, with no hand-set gain, on
surface sensing and on a wired-pipe MWD (engagement at 10 rad/s, the law on the well)."""

from __future__ import annotations

import pytest

from hil.engines.simulate import EngineOptions, simulate
from hil.evaluation.metrics import run_metrics
from hil.scenarios.scenario import engagement
from rigkit.well import default_well

LINKS = {"surface": (100.0, {"mwd": {"profile": "none"}}), "mwd": (200.0, {})}


@pytest.mark.parametrize("length_m", [500.0, 1000.0, 2500.0, 4000.0, 6000.0])
@pytest.mark.parametrize("sensing", sorted(LINKS))
def test_default_tuning_holds_the_request_on_any_string(length_m, sensing):
    well = default_well().with_changes(length_m=length_m)
    rate, tables = LINKS[sensing]
    for setpoint in (5.0, 10.0):
        scenario = engagement(
            10.0,
            "product",
            setpoint=setpoint,
            duration_s=max(60.0, 40.0 * well.constants().tau),
            well=well,
            rate_hz=rate,
            tables={**tables, "law": {"sensing": sensing}},
        )
        trace = simulate(scenario, EngineOptions())
        metrics = run_metrics(
            trace.t, trace.bit_speed, trace.axial_y, trace.surface_torque, setpoint
        )
        assert metrics["stick_fraction"] == 0.0, (length_m, sensing, setpoint)
        assert abs(metrics["bit_speed_error"]) <= 0.01, (length_m, sensing, setpoint, metrics)
