"""Weight on bit as the second input, in the closed loop of the runtime and the plant's
drawworks (virtual time): the law told the paper's well, the rig's WOB read off the
drawworks, the request driven below the floor by the driller's script."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from controller.floor import max_wob_for_request, stick_slip_floor, told_friction
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import scenario_from_mapping
from rigkit.settings import SettingsError
from rigkit.well import default_well

WELL = default_well()
W0 = WELL.weight_on_bit_n
ZETA = WELL.constants().impedance


def _tables(mode: str, script: list[dict[str, Any]], duration: float = 100.0, **extra: Any):
    tables: dict[str, Any] = {
        "scenario": {"omega0": 10.0, "duration_s": duration},
        "drawworks": {"enabled": True},
        "wob": {"mode": mode},
        "law": {"mode": "product", "setpoint": 10.0, "well": ""},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
        "loop": {"rate_hz": 100.0, "mode": "lockstep"},
        "operator": script,
    }
    for section, body in extra.items():
        tables[section] = {**tables.get(section, {}), **body}
    return tables


def _run(tables):
    return run_virtual(scenario_from_mapping(tables, "wob"))


def _wob_trace(run) -> np.ndarray:
    """(t [s], the WOB the rig reads [N]) at every status."""
    return np.array([(s["t_s"], s["weight_on_bit_n"]) for s in run.statuses])


@pytest.mark.parametrize("request_rad_s", [2.5, 2.0])
def test_command_holds_a_request_below_the_floor_on_less_weight(request_rad_s):
    script = [{"at_s": 30.0, "setpoint": request_rad_s}]
    run = _run(_tables("command", script, duration=200.0))
    held = run.summary["segments"][-1]
    assert held["stuck_s"] == 0.0  # not one stick phase, the way down included
    assert abs(held["bit_speed_error"]) <= 0.01
    assert not run.summary["stick_slip"]
    static = max_wob_for_request(told_friction(WELL), ZETA, request_rad_s) / W0
    wob = _wob_trace(run)
    late = wob[wob[:, 0] >= 115.0, 1] / W0  # the held segment's last half
    assert late.max() <= static  # never above the static bound, where the bit stick-slips
    assert late.min() >= 0.3  # nor below [wob] min_fraction of the driller's
    assert late.mean() >= static - 0.05  # the static bound (70 %, 44 %) minus 5 points
    assert run.summary["wob_min_n"] < W0 and run.summary["rop_mean_m_s"] > 0.0


def test_the_wob_goes_back_to_the_drillers_once_the_request_allows_it():
    script = [{"at_s": 30.0, "setpoint": 2.5}, {"at_s": 100.0, "setpoint": 10.0}]
    run = _run(_tables("command", script, duration=160.0))
    wob = _wob_trace(run)
    after = wob[wob[:, 0] >= 100.0]
    back = after[after[:, 1] >= 0.99 * W0, 0]
    assert back.size and back[0] - 100.0 <= 30.0
    assert run.summary["segments"][-1]["stuck_s"] == 0.0


def test_advise_leaves_the_wob_to_the_driller_and_moves_the_floor_with_it():
    script = [{"at_s": 20.0, "wob_n": 1.3 * W0}, {"at_s": 40.0, "setpoint": 3.0}]
    run = _run(_tables("advise", script, duration=60.0))
    wob = _wob_trace(run)
    assert wob[-1, 1] == pytest.approx(1.3 * W0, rel=1e-3)  # the driller's WOB, untouched
    floors = np.array([(s["t_s"], s["stick_slip_floor_rad_s"]) for s in run.statuses])
    heavier = stick_slip_floor(told_friction(WELL.with_changes(weight_on_bit_n=1.3 * W0)), ZETA)
    shown = floors[(floors[:, 0] >= 30.0), 1]
    assert shown == pytest.approx(heavier, rel=0.02)  # within 10 s of the change of WOB
    alarms = [s for s in run.statuses if s["t_s"] >= 40.0 and s["t_s"] <= 50.0]
    assert any(a["name"] == "below_floor" for s in alarms for a in s["alarms"])


def test_a_drawworks_too_slow_to_follow_is_not_answering_and_the_law_goes_on_alone():
    script = [{"at_s": 20.0, "setpoint": 2.5}]
    tables = _tables("command", script, duration=60.0, drawworks={"rate_limit_n_s": 50.0})
    tables["wob"]["answer_timeout_s"] = 5.0
    run = _run(tables)
    said = [text for _, text in run.events if "drawworks not answering" in text]
    assert said
    assert run.summary["controller"]["wob"]["command_n"] == pytest.approx(W0)
    assert run.summary["controller"]["state"] == "active"


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"drawworks": {"enabled": False}}, r"wob\.mode"),
        ({"wob": {"min_fraction": 0.0}}, r"wob\.min_fraction"),
        ({"wob": {"min_fraction": 1.5}}, r"wob\.min_fraction"),
        ({"drawworks": {"rate_limit_n_s": 0.0}}, r"drawworks\.rate_limit_n_s"),
        ({"drawworks": {"min_wob_n": 40e3}}, r"wob\.driller_wob_n"),  # 0.3 W0 below it
        ({"wob": {"mode": "auto"}}, r"wob\.mode"),
    ],
)
def test_a_wob_setup_the_rig_cannot_hold_is_refused_naming_the_key(change, key):
    tables = _tables("command", [])
    for section, body in change.items():
        tables[section] = {**tables[section], **body}
    with pytest.raises(SettingsError, match=key):
        scenario_from_mapping(tables, "bad")


def test_a_drillers_wob_outside_the_drawworks_is_refused_naming_the_action():
    tables = _tables("advise", [{"at_s": 5.0, "wob_n": 400e3}])
    with pytest.raises(SettingsError, match=r"operator\.wob_n"):
        scenario_from_mapping(tables, "bad")


def test_the_compiled_engine_refuses_a_drawworks():
    from hil.engines.simulate import EngineOptions, simulate

    scenario = scenario_from_mapping(_tables("off", [], duration=1.0), "compiled")
    with pytest.raises(ValueError, match=r"drawworks\.enabled"):
        simulate(scenario, EngineOptions(engine="compiled"))


def test_the_plant_replays_a_logged_wob_beside_its_scenario(tmp_path):
    """A calibration's replay.csv (t_s, wob_n among its columns) read beside the scenario:
    the plant's WOB follows it (+-20 % over 10 s), as the summary's WOB figures show."""
    t = np.arange(0.0, 30.0, 0.01)
    wob = W0 * (1.0 + 0.2 * np.sin(2 * np.pi * t / 10.0))
    table = np.column_stack([t, np.full(t.size, 5.0), wob])
    header = "t_s,bit_speed_rad_s,wob_n"
    np.savetxt(tmp_path / "replay.csv", table, delimiter=",", header=header, comments="")
    tables = _tables("off", [], duration=20.0)
    tables["drawworks"] = {
        "enabled": True,
        "wob_log": "replay.csv",
        "time_constant_s": 0.05,
        "rate_limit_n_s": 1e6,
    }
    run = run_virtual(scenario_from_mapping(tables, "wob", tmp_path))
    assert run.summary["wob_min_n"] == pytest.approx(0.8 * W0, rel=0.005)
    assert run.summary["wob_mean_n"] == pytest.approx(W0, rel=0.005)  # two whole periods
