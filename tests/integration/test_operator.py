"""The driller's script: a run 10 -> 5 -> 12 rad/s with a hand-back and a re-engage in
between holds every request it is given, moves the top drive no faster than the command
limiter allows at any action, and says what it did; bad actions are refused with a reason
and never move the command out of its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import ControllerConfig
from controller.operator import OperatorAction
from controller.safety import SafetySettings
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import load_scenario, scenario_from_mapping
from rigkit.settings import SettingsError, from_mapping

RATE_LIMIT = SafetySettings().max_acceleration  # rad/s^2, the command limiter's


@pytest.fixture(scope="module")
def scripted(library_run):
    return library_run("driller_script")


@pytest.mark.slow
def test_every_active_segment_holds_its_request(scripted):
    segments = scripted.summary["segments"]
    expected = [  # (start, end, setpoint, engaged): the script of driller_script.toml
        (0.0, 40.0, 10.0, True),
        (40.0, 80.0, 5.0, True),
        (80.0, 110.0, 5.0, False),
        (110.0, 140.0, 5.0, True),
        (140.0, 200.0, 12.0, True),
    ]
    # the edges are the script's times; the last ends at the plant's last sample
    got = [(s["start_s"], round(s["end_s"], 2), s["setpoint"], s["engaged"]) for s in segments]
    assert got == expected
    period = 1.0 / load_scenario("driller_script").rate_hz
    for segment in segments:
        # never a command step above what the limiter allows in one period
        assert segment["max_command_step"] <= RATE_LIMIT * period + 1e-9
        if segment["engaged"]:
            assert segment["stick_slip"] is False
            assert segment["bit_speed_mean"] == pytest.approx(segment["setpoint"], rel=0.01)


@pytest.mark.slow
def test_handing_back_holds_the_drive_and_reengaging_is_bumpless(scripted):
    ticks = scripted.ticks  # t, command, z_delayed, zdot, source, z's t
    t, command = ticks[:, 0], ticks[:, 1]
    handed = (t > 80.0) & (t < 110.0)
    # the drive holds one speed while handed back (the operator's: the bit at 5 rad/s)
    assert np.ptp(command[handed][10:]) < 1e-9
    z = scripted.records["bit_speed"][
        (scripted.records["t"] > 95.0) & (scripted.records["t"] < 110.0)
    ]
    assert np.mean(z) == pytest.approx(5.0, rel=0.01)
    around = (t > 109.0) & (t < 111.0)
    assert np.max(np.abs(np.diff(command[around]))) <= RATE_LIMIT * 0.01 + 1e-9
    texts = [text for _, text in scripted.events]
    assert "state: active -> standby (handed back)" in texts
    assert "state: standby -> active (feedback)" in texts
    assert scripted.controller.stats()["sources"]["disengaged"] == pytest.approx(3000, abs=2)


@pytest.mark.slow
def test_the_request_moves_at_the_operators_rate(scripted):
    # from 10 to 5 rad/s at 0.5 rad/s^2: the law's request takes 10 s; the bit follows it
    t, z = scripted.records["t"], scripted.records["bit_speed"]
    mid = (t > 44.0) & (t < 46.0)  # 4-6 s into the ramp: the request is between 8 and 7
    assert 6.5 < np.mean(z[mid]) < 8.5


def _data(actions, duration=20.0):
    """A run engaged at 10 rad/s asked for 8, with these operator actions."""
    return {
        "scenario": {"omega0": 10.0, "duration_s": duration},
        "law": {"mode": "product", "setpoint": 8.0},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
        "loop": {"rate_hz": 100.0},
        "operator": actions,
    }


def _run(actions, duration=20.0, laws=()):
    scenario = scenario_from_mapping(_data(actions, duration), "operator")
    if laws:
        scenario = _with_laws(scenario, laws)
    return run_virtual(scenario, "can")


def _with_laws(scenario, laws):
    """The scenario with the laws the operator may switch to: ``[operator] laws`` is a
    controller table the scenario's ``[[operator]]`` actions leave free."""
    from dataclasses import replace

    operator = replace(scenario.controller.operator, laws=list(laws))
    return replace(scenario, controller=replace(scenario.controller, operator=operator))


def test_bad_actions_are_refused_with_a_reason_and_move_nothing():
    run = _run(
        [
            {"at_s": 5.0, "setpoint": 1e6},
            {"at_s": 6.0, "setpoint": -3.0},
            {"at_s": 7.0, "law": "paper"},  # not among the allowed laws
            {"at_s": 8.0, "engage": True},  # already engaged
        ]
    )
    texts = [text for _, text in run.events]
    assert sum(text.startswith("operator: refused setpoint") for text in texts) == 2
    assert any("law 'paper' not allowed" in text for text in texts)
    assert run.summary["bit_speed_mean"] == pytest.approx(8.0, rel=0.01)
    command = run.ticks[:, 1]
    safety = SafetySettings()
    assert np.all(np.isfinite(command))
    assert np.all((command >= safety.min_speed) & (command <= safety.max_speed))
    assert np.max(np.abs(np.diff(command))) <= safety.max_acceleration * 0.01 + 1e-9


def test_an_allowed_law_switch_is_bumpless():
    data_actions = [{"at_s": 10.0, "law": "softspeed"}]
    run = _run(data_actions)
    # allowed only when the config lists it
    assert any("not allowed" in text for _, text in run.events)
    run = _run(data_actions, duration=40.0, laws=["softspeed"])
    texts = [text for _, text in run.events]
    assert "operator: law softspeed" in texts
    command = run.ticks[:, 1]
    assert np.max(np.abs(np.diff(command))) <= RATE_LIMIT * 0.01 + 1e-9
    assert run.summary["stick_slip"] is False


@pytest.mark.parametrize(
    "action",
    [
        {"at_s": 1.0},
        {"at_s": 1.0, "setpoint": 5.0, "engage": True},
        {"at_s": -1.0, "setpoint": 5.0},
        {"at_s": math.inf, "setpoint": 5.0},
        {"at_s": 1.0, "setpoint": "fast"},
        {"at_s": 1.0, "engage": "yes"},
    ],
)
def test_a_malformed_script_is_a_config_error(action):
    with pytest.raises(SettingsError):
        from_mapping(ControllerConfig, {"operator": {"script": [action]}})


def test_a_script_out_of_time_order_is_a_config_error():
    with pytest.raises(SettingsError, match="time order"):
        from_mapping(
            ControllerConfig,
            {
                "operator": {
                    "script": [{"at_s": 5.0, "engage": False}, {"at_s": 1.0, "engage": True}]
                }
            },
        )
    assert OperatorAction(at_s=1.0, law="paper").describe() == "law paper"


ACTIONS = st.one_of(
    st.builds(
        dict,
        setpoint=st.one_of(
            st.floats(allow_nan=True, allow_infinity=True), st.floats(-10, 200), st.just(5.0)
        ),
    ),
    st.builds(dict, engage=st.booleans()),
    st.builds(dict, law=st.sampled_from(["product", "paper", "softspeed", "stiff"])),
)


@settings(max_examples=8, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 14.0), ACTIONS), max_size=12))
def test_any_operator_input_keeps_the_command_within_its_limits(script):
    """Random actions (out of range, NaN, too fast one after another, racing an engage):
    every command finite, inside the limiter's range, moving at most its rate a period."""
    actions = [{"at_s": round(t, 2), **a} for t, a in sorted(script, key=lambda x: x[0])]
    if any(not math.isfinite(a.get("setpoint", 0.0)) for a in actions):
        with pytest.raises(SettingsError, match="finite"):  # a script is a config: refused
            scenario_from_mapping(_data(actions), "fuzz")
        return
    run = _run(actions, duration=15.0, laws=["softspeed", "stiff"])
    command = run.ticks[:, 1]
    safety = SafetySettings()
    assert np.all(np.isfinite(command))
    assert np.all((command >= safety.min_speed) & (command <= safety.max_speed))
    assert np.max(np.abs(np.diff(command))) <= safety.max_acceleration * 0.01 + 1e-9


def test_the_summary_follows_the_drillers_request():
    # engaged at 10, asked for 8, then for 6 at 5 s: the last half (15-30 s) is held at 6
    run = _run([{"at_s": 5.0, "setpoint": 6.0}], duration=30.0)
    t, z = run.records["t"], run.records["bit_speed"]
    assert np.mean(z[t >= 15.0]) == pytest.approx(6.0, rel=0.01)
    assert run.summary["bit_speed_error"] == pytest.approx(0.0, abs=0.01)  # not 6/8 - 1
    assert run.summary["settle_s"] is not None and run.summary["settle_s"] < 15.0


def test_a_refused_setpoint_opens_a_segment_but_leaves_the_request_in_force():
    # 1e-300 rad/s is outside the operator's range: refused, the bit held at 8 all along
    run = _run([{"at_s": 10.0, "setpoint": 1e-300}], duration=30.0)
    assert any("refused setpoint 1e-300" in text for _, text in run.events)
    first, second = run.summary["segments"]
    assert (first["setpoint"], second["setpoint"]) == (8.0, 8.0)
    assert second["opened_by"] == "operator"
    assert second["bit_speed_error"] == pytest.approx(0.0, abs=0.01)
