"""Built-in scenarios through the real services, where the services' path differs from the
offline engine's: a top drive with inertia, no MWD tool (the observer on surface signals),
the tool's clock, link faults on the bus, and a driller's script played by the controller
process.  Each run is checked against its scenario's ``[expect]`` table, as offline (the
physics of the rest of the library is the offline test's: tests/integration)."""

from __future__ import annotations

import pytest

from hil.harness.session import run_hil
from hil.scenarios.scenario import load_scenario, scenario_from_mapping

pytestmark = [pytest.mark.process]


@pytest.mark.parametrize(
    "name", ["top_drive_inertia", "surface_only", "clock_offset_1s", "corrupt_frames"]
)
def test_a_builtin_scenario_runs_through_the_services(tmp_path, name):
    scenario = load_scenario(name)
    summary = run_hil(scenario, "can", tmp_path)
    assert scenario.expect.failures(summary) == []
    if name == "surface_only":
        assert summary["sensing"] == "surface" and summary["mwd_profile"] == "none"


def test_a_scripted_driller_through_the_services(tmp_path):
    """The controller process plays the script (the library's driller_script, its
    segments shortened); segments come from the plant's signals and the commands in the
    controller's trace."""
    library = load_scenario("driller_script").tables
    script = [
        {"at_s": 15.0, "setpoint": 5.0},
        {"at_s": 25.0, "engage": False},
        {"at_s": 30.0, "engage": True},
        {"at_s": 40.0, "setpoint": 12.0},
    ]
    data = {**library, "operator": script, "scenario": {"omega0": 10.0, "duration_s": 50.0}}
    summary = run_hil(scenario_from_mapping(data, "short_script"), "can", tmp_path)
    segments = summary["segments"]
    assert [s["engaged"] for s in segments] == [True, True, False, True, True]
    assert [s["setpoint"] for s in segments] == [10.0, 5.0, 5.0, 5.0, 12.0]
    for segment in segments:
        assert segment["max_command_step"] <= 60.0 * 0.01 + 1e-9  # the limiter's, a period
    assert segments[0]["stick_slip"] is False
    assert segments[0]["bit_speed_mean"] == pytest.approx(10.0, rel=0.01)
    assert summary["controller"]["sources"]["disengaged"] > 400  # 5 s handed back at 100 Hz


def test_the_wob_is_commanded_through_the_services(tmp_path):
    """The library's wob_assist over Zenoh: the WOB command under the top drive's lease,
    the drawworks' status back; the run shortened (the WOB comes off, the speed follows)."""
    library = load_scenario("wob_assist").tables
    data = {
        **library,
        "scenario": {"omega0": 10.0, "duration_s": 60.0},
        "operator": [{"at_s": 10.0, "setpoint": 2.5}],
        "expect": {},
    }
    summary = run_hil(scenario_from_mapping(data, "short_wob"), "zenoh", tmp_path)
    well_wob = 97347.0
    plant, controller = summary["plant"], summary["controller"]
    assert plant["drawworks"]["commands_applied"] > 1000  # one a period, once engaged
    assert sum(plant["gateway"]["wob_refused"].values()) == 0
    assert controller["wob"]["commands_sent"] >= plant["drawworks"]["commands_applied"]
    assert summary["wob_min_n"] < 0.75 * well_wob  # the weight came off for 2.5 rad/s
    assert summary["segments"][-1]["stuck_s"] == 0.0
