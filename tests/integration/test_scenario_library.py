"""Every built-in scenario: listed with a line saying what it shows, run offline (the
controller's own runtime in virtual time), and found to do what that line says; the key
reference is the one the code generates."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import main
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.library import builtin_scenarios, scenario_catalogue
from hil.scenarios.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


def stick_free_near(setpoint, rel):
    def check(summary, controller, plant):
        assert summary["stick_slip"] is False
        assert summary["bit_speed_mean"] == pytest.approx(setpoint, rel=rel)

    return check


def never_engages(summary, controller, plant, events):
    assert controller["sources"]["feedback"] == 0
    said = [(t, text) for t, text in events if text.startswith("feedback not engaged")]
    assert len(said) == 1 and 5.0 <= said[0][0] < 5.1
    assert "latency above 372 ms" in said[0][1]


def stick_slips(summary, controller, plant):
    assert summary["stick_slip"] is True


def stick_free(summary, controller, plant):
    assert summary["stick_slip"] is False


def with_clock(offset_s, within_s):
    def check(summary, controller, plant):
        stick_free_near(8.0, 0.02)(summary, controller, plant)
        assert summary["mwd_clock_offset_estimate_s"] == pytest.approx(offset_s, abs=within_s)

    return check


def with_refused(*reasons):
    """Held at 8 rad/s, the link's bad frames refused for these reasons (at least 10 each)."""

    def check(summary, controller, plant):
        stick_free_near(8.0, 0.01)(summary, controller, plant)
        for reason in reasons:
            assert controller["rejected"][reason] >= 10, controller["rejected"]

    return check


def holds_every_engaged_segment(summary, controller, plant):
    engaged = [s for s in summary["segments"] if s["engaged"]]
    assert [s["setpoint"] for s in engaged] == [10.0, 5.0, 5.0, 12.0]
    for segment in engaged:
        assert segment["stick_slip"] is False
        assert segment["bit_speed_mean"] == pytest.approx(segment["setpoint"], rel=0.01)


# what each scenario's first line promises, from the issues' measured figures
EXPECTED = {
    "driller_script": holds_every_engaged_segment,
    "demo": stick_free_near(8.0, 0.01),
    "realtime_demo": None,  # the wall clock: run in the HIL tests
    "low_speed_3": stick_free_near(3.0, 0.01),
    "robust_wob0_7": stick_free_near(5.0, 0.02),
    "robust_wob1_3": stick_free_near(5.0, 0.02),
    "robust_len0_9": stick_free_near(5.0, 0.02),
    "robust_len1_1": stick_free_near(5.0, 0.02),
    "robust_tauhat0_9": stick_free_near(5.0, 0.02),
    "robust_tauhat1_1": stick_free_near(5.0, 0.02),
    "dist_paper": stick_free_near(5.0, 0.01),
    "dist_big": stick_free,  # held, its mean some 8 % low
    "top_drive_inertia": stick_free_near(5.0, 0.01),
    "latency_jitter_dropouts": stick_free_near(8.0, 0.03),
    "latency_beyond_tau": never_engages,
    "reordered_frames": with_refused("repeated_sequence"),
    "corrupt_frames": with_refused("implausible_jump", "tool_fault", "future"),
    "surface_only": stick_free_near(5.0, 0.01),
    "mud_pulse_fused": stick_free_near(5.0, 0.005),
    "surface_bias_fused": stick_free_near(5.0, 0.005),
    "memory_tool": stick_free_near(5.0, 0.01),
    "clock_offset_1s": with_clock(1.0, 0.005),
    "clock_drift_100ppm": stick_free_near(8.0, 0.02),
    "clock_step_300ms": with_clock(0.3, 0.005),
    "baseline_stiff": stick_slips,
    "baseline_softspeed": stick_free_near(5.0, 0.01),
    "baseline_softtorque": stick_free_near(5.0, 0.05),  # the rigs' laws settle in 18-22 s
    "baseline_ztorque": stick_free_near(5.0, 0.05),
}


def test_every_builtin_scenario_is_listed_with_what_it_shows(capsys):
    assert set(builtin_scenarios()) == set(EXPECTED)
    assert main(["hil", "scenarios"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(EXPECTED)
    for (name, text), line in zip(scenario_catalogue(), lines, strict=True):
        assert line.split()[0] == name
        assert len(text) > 20 and text in line


@pytest.mark.parametrize("name", sorted(n for n, check in EXPECTED.items() if check))
def test_a_builtin_scenario_does_what_it_says_offline(name):
    scenario = load_scenario(name)
    run = run_virtual(scenario, scenario.plant.get("mwd", {}).get("transport", "can"))
    controller, plant = run.controller.stats(), run.plant.stats()
    check = EXPECTED[name]
    if check is never_engages:
        check(run.summary, controller, plant, run.events)
    else:
        check(run.summary, controller, plant)


def test_a_relative_well_is_read_beside_the_scenario(tmp_path):
    (tmp_path / "wells").mkdir()
    text = (REPO / "rigkit" / "default_well.toml").read_text()
    (tmp_path / "wells" / "long.toml").write_text(text.replace("1172.0", "2344.0"))
    (tmp_path / "mine.toml").write_text(
        '[scenario]\nomega0 = 10.0\nwell = "wells/long.toml"\n[law]\nsetpoint = 8.0\n'
    )
    scenario = load_scenario(str(tmp_path / "mine.toml"))
    config = scenario.controller_config({})
    # tau = L sqrt(I / (G J)) of the doubled string
    assert config.law.tau == pytest.approx(2344.0 * (0.095 / (79.3e9 * 1.19e-5)) ** 0.5)
