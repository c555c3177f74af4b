"""Built-in scenarios through the real services: each kind of section (a well file beside
the scenario, a top drive with inertia, an MWD profile, the tool's clock, link faults, a
baseline law, the wall clock) reaches both processes and runs as it does offline."""

from __future__ import annotations

import pytest

from hil.harness.session import run_hil
from hil.scenarios.scenario import load_scenario


@pytest.mark.parametrize(
    ("name", "setpoint"),
    [
        ("robust_wob1_3", 5.0),
        ("top_drive_inertia", 5.0),
        ("surface_only", 5.0),
        ("clock_offset_1s", 8.0),
        ("corrupt_frames", 8.0),
        ("baseline_softspeed", 5.0),
    ],
)
def test_a_builtin_scenario_runs_through_the_services(tmp_path, name, setpoint):
    summary = run_hil(load_scenario(name), "can", tmp_path)
    assert summary["stick_slip"] is False
    assert summary["bit_speed_mean"] == pytest.approx(setpoint, rel=0.03)
    if name == "clock_offset_1s":
        assert summary["mwd_clock_offset_estimate_s"] == pytest.approx(1.0, abs=0.005)
    if name == "surface_only":
        assert summary["sensing"] == "surface" and summary["mwd_profile"] == "none"
    if name == "corrupt_frames":
        assert summary["controller"]["rejected"]["implausible_jump"] > 0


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
        if segment["engaged"]:
            assert segment["stick_slip"] is False
            assert segment["bit_speed_mean"] == pytest.approx(segment["setpoint"], rel=0.01)
    assert summary["controller"]["sources"]["disengaged"] > 2900
