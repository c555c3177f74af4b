"""Built-in scenarios through the real services: each kind of section (a well file beside
the scenario, a top drive with inertia, an MWD profile, the tool's clock, link faults, a
baseline law, the wall clock) reaches both processes and runs as it does offline."""

from __future__ import annotations

import pytest

from hil.harness.scenario import load_scenario
from hil.harness.session import run_hil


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
