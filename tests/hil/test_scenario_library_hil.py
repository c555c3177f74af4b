"""Built-in scenarios through the real services: each kind of section (a well file beside
the scenario, a top drive with inertia, an MWD profile, the tool's clock, link faults, a
baseline law, the wall clock) reaches both processes and runs as it does offline."""

from __future__ import annotations

import pytest

from hil.harness.session import run_hil
from hil.scenarios.scenario import load_scenario

pytestmark = [pytest.mark.process]


@pytest.mark.parametrize(
    "name",
    [
        "robust_wob1_3",  # a well file beside the scenario
        "top_drive_inertia",  # a top drive with inertia
        "surface_only",  # no MWD tool: the observer on surface signals
        "clock_offset_1s",  # the tool's clock
        "corrupt_frames",  # link faults on the bus
        "baseline_softspeed",  # a baseline law
    ],
)
def test_a_builtin_scenario_runs_through_the_services(tmp_path, name):
    scenario = load_scenario(name)
    summary = run_hil(scenario, "can", tmp_path)
    assert scenario.expect.failures(summary) == []
    if name == "surface_only":
        assert summary["sensing"] == "surface" and summary["mwd_profile"] == "none"


def test_the_realtime_demo_runs_on_the_wall_clock(tmp_path):
    summary = run_hil(load_scenario("realtime_demo"), "zenoh", tmp_path, duration=12.0)
    # paced by the wall clock: its ticks have a lateness (a lockstep run has none)
    assert summary["mode"] == "realtime"
    assert summary["timing"]["lateness_ms"]["count"] == summary["controller"]["ticks"] > 1000
    assert summary["controller"]["sources"]["feedback"] > 0


def test_a_scripted_driller_through_the_services(tmp_path):
    # the controller process plays the script; segments come from the plant's signals and
    # the commands in the controller's trace
    summary = run_hil(load_scenario("driller_script"), "can", tmp_path)
    segments = summary["segments"]
    assert [s["engaged"] for s in segments] == [True, True, False, True, True]
    assert [s["setpoint"] for s in segments] == [10.0, 5.0, 5.0, 5.0, 12.0]
    for segment in segments:
        assert segment["max_command_step"] <= 60.0 * 0.01 + 1e-9  # the limiter's, a period
    assert load_scenario("driller_script").expect.failures(summary) == []
    assert summary["controller"]["sources"]["disengaged"] > 2900
