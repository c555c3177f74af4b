"""Both services as processes, through their entry points, over Zenoh and virtual CAN.

The demo over virtual CAN in lockstep and the demo on the wall clock over Zenoh are each
run once (``shared_run``) and serve every test about them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.engines.simulate import EngineOptions, simulate
from hil.evaluation.metrics import METRIC_KEYS, TRACKING_KEYS
from hil.harness.session import run_hil
from hil.review.report import review
from hil.review.rrd import read_rrd
from hil.review.table import run_table
from hil.scenarios.scenario import engagement, load_scenario, scenario_from_mapping

pytestmark = [pytest.mark.process]


def test_lockstep_over_can_suppresses_stick_slip_and_writes_merged_traces(shared_run):
    summary, tmp_path = shared_run("demo", "can")
    for key in (*METRIC_KEYS, *TRACKING_KEYS):
        assert key in summary
    assert summary["stick_slip"] is False
    assert summary["bit_speed_mean"] == pytest.approx(8.0, rel=0.02)
    assert summary["bit_speed_error"] == pytest.approx(summary["bit_speed_mean"] / 8.0 - 1.0)
    # the same engagement without control stick-slips and bounces
    open_loop = simulate(engagement(10.0, duration_s=60.0))
    tail = open_loop.t > 30.0
    assert open_loop.stuck[tail].mean() > 0.3
    # the break-away kick is still decaying (damping time 4.6 s), bit bounce is not
    assert summary["axial_p2p"] < 0.25 * float(np.ptp(open_loop.axial_y[tail]))
    assert summary["controller"]["sync_timeouts"] == 0
    assert summary["plant"]["command_timeouts"] == 0
    assert (
        json.loads((tmp_path / "summary.json").read_text())["recording_id"]
        == summary["recording_id"]
    )
    contents = read_rrd(tmp_path / "controller.rrd")
    read_rrd(tmp_path / "plant.rrd", contents)
    assert set(contents.recording_ids) == {summary["recording_id"]}
    ticks = summary["controller"]["ticks"]
    assert len(contents.series["controller/command"][0]) == ticks
    assert len(contents.series["plant/bit_speed"][0]) == summary["plant"]["steps"] + 1
    assert any(text == "feedback engaged" for _, _, _, text in contents.events)
    assert_rerun_native(tmp_path, contents)


def assert_rerun_native(run_dir, contents):
    """Rerun's own tools take the run: each file verifies, and both load as one table
    whose columns hold what our reader found in each file."""
    rerun = Path(sys.executable).with_name("rerun")
    for name in ("controller.rrd", "plant.rrd"):
        done = subprocess.run(
            [str(rerun), "rrd", "verify", str(run_dir / name)], capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
    table = run_table(run_dir)
    assert set(table["rerun_segment_id"]) == set(contents.recording_ids)
    # the recipe in docs/traces.md, as written there, gives the same table
    docs = (Path(__file__).resolve().parents[2] / "docs" / "traces.md").read_text()
    recipe = docs.split("```python\n", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(recipe.replace('Path("runs/demo")', f"Path({str(run_dir)!r})"), scope)
    assert scope["table"].shape == table.shape
    np.testing.assert_array_equal(
        np.sort([float(v[0]) for v in scope["bit"]["/plant/bit_speed:Scalars:scalars"]]),
        np.sort(contents.series["plant/bit_speed"][1]),
    )
    for entity in ("plant/bit_speed", "controller/command", "controller/z_delayed"):
        column = table[f"/{entity}:Scalars:scalars"].dropna()
        values = np.array([float(v[0]) for v in column])
        np.testing.assert_array_equal(np.sort(values), np.sort(contents.series[entity][1]))


def test_lockstep_over_zenoh_equals_the_in_process_simulation(tmp_path):
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 40.0, "duration_s": 20.0},
            "law": {"mode": "paper", "setpoint": 40.0},
            "safety": {"max_acceleration": 5000.0},
            "actuator": {"max_acceleration": 5000.0},
            "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.02},
            "loop": {"rate_hz": 100.0},
        },
        "equivalence",
    )
    run_hil(scenario, "zenoh", tmp_path)
    data = np.load(tmp_path / "plant_trace.npz")
    ref = simulate(
        engagement(40.0, "paper", duration_s=20.0),
        EngineOptions(every_step=True, ideal_actuator=True),
    )
    z_ref = np.interp(data["t"], ref.t, ref.bit_speed)
    rms = float(np.sqrt(np.mean((data["bit_speed"] - z_ref) ** 2)))
    assert rms < 0.01 * float(np.ptp(z_ref))


REALTIME_S = 8.0


def test_realtime_over_zenoh_runs_on_the_wall_clock(shared_run):
    summary, _ = shared_run("demo", "zenoh", "realtime", REALTIME_S)
    timing = summary["timing"]
    assert summary["mode"] == "realtime"
    assert timing["ticks"] > 0.8 * REALTIME_S * 100
    assert timing["lateness_ms"]["count"] == timing["ticks"] == summary["controller"]["ticks"]
    assert summary["controller"]["sources"]["feedback"] > 0
    # the plant starts its clock once set up: no second of catching up while commands go by
    assert summary["plant"]["commands_applied"] > 0.9 * timing["ticks"]
    assert summary["latency_ms"]["p50"] == pytest.approx(50.0, abs=10.0)  # the MWD's 50 ms


def test_two_lockstep_demo_runs_are_bit_identical_and_match_simulate(tmp_path, shared_run):
    """The demo twice over virtual CAN: equal metrics to the byte and equal traces, value
    for value; and the offline ``simulate --controller product`` of the same case agrees."""
    first, first_dir = shared_run("demo", "can")
    runs = [first, run_hil(load_scenario("demo"), "can", tmp_path)]
    folders = [first_dir, tmp_path]
    metrics = [json.dumps({k: s[k] for k in METRIC_KEYS}, sort_keys=True) for s in runs]
    assert metrics[0] == metrics[1]
    planted = [np.load(folder / "plant_trace.npz") for folder in folders]
    for name in ("bit_speed", "top_drive_speed", "torque_on_bit", "axial_y", "surface_torque"):
        assert np.array_equal(planted[0][name], planted[1][name]), name
    traces = [read_rrd(folder / "controller.rrd") for folder in folders]
    for path in ("controller/command", "controller/u", "controller/z_delayed", "controller/source"):
        (t1, v1), (t2, v2) = traces[0].series[path], traces[1].series[path]
        assert np.array_equal(t1, t2) and np.array_equal(v1, v2), path
    assert runs[0]["controller"]["sync_timeouts"] == 0
    assert [r["plant"]["probe_timeouts"] for r in runs] == [0, 0]
    offline = simulate(
        engagement(10.0, "product", setpoint=8.0, duration_s=60.0),
        EngineOptions(engine="runtime"),
    )
    z = planted[0]["bit_speed"]
    z_offline = np.interp(planted[0]["t"], offline.t, offline.bit_speed)
    assert float(np.sqrt(np.mean((z - z_offline) ** 2))) < 0.01 * float(np.ptp(z))


@pytest.mark.parametrize("transport", ["zenoh"])  # CAN: the library's clock_offset_1s
def test_services_estimate_the_tool_clock_over_the_link(tmp_path, transport):
    """The controller service probes the plant's tool over the real link (CAN frames on the
    python-can-remote bus, or a Zenoh key) and files its stamps on its own clock."""
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": 20.0},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {"latency_s": 0.03, "clock_offset_s": 1.0},
            "loop": {"rate_hz": 100.0},
        },
        "clock",
    )
    summary = run_hil(scenario, transport, tmp_path)
    assert summary["mwd_clock_offset_estimate_s"] == pytest.approx(1.0, abs=0.005)
    assert (summary["sensing"], summary["mwd_profile"]) == ("mwd", "wired_pipe")
    assert summary["stick_slip"] is False
    assert summary["bit_speed_mean"] == pytest.approx(8.0, rel=0.01)


def test_a_memory_tool_sends_nothing_and_leaves_its_log(tmp_path):
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": 10.0},
            "law": {"mode": "product", "setpoint": 8.0, "sensing": "surface"},
            "mwd": {"profile": "memory", "clock_offset_s": 2.0},
            "loop": {"rate_hz": 100.0},
        },
        "memory",
    )
    summary = run_hil(scenario, "can", tmp_path)
    assert summary["mwd_profile"] == "memory"
    assert summary["mwd_clock_offset_estimate_s"] is None
    log = np.loadtxt(tmp_path / "mwd_memory_log.csv", delimiter=",", skiprows=1)
    assert log.shape[0] == pytest.approx(200 * 10, abs=3)  # every sample, on the tool's clock
    assert log[0, 0] == pytest.approx(2.0, abs=0.01)


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_review_agrees_with_the_runs_summary_figure_for_figure(shared_run, mode):
    if mode == "lockstep":
        summary, tmp_path = shared_run("demo", "can")
    else:
        summary, tmp_path = shared_run("demo", "zenoh", "realtime", REALTIME_S)
    report, _ = review(tmp_path)
    for key in (*METRIC_KEYS, *TRACKING_KEYS):
        assert report[key] == pytest.approx(summary[key], rel=1e-9, abs=1e-12), key
    assert report["ticks"] == summary["controller"]["ticks"]
    assert report["sources"] == summary["controller"]["sources"]
    for key in ("compute_ms", "lateness_ms"):
        assert report["timing"][key] == pytest.approx(summary["timing"][key], rel=1e-9), key
    assert report["latency_ms"] == pytest.approx(summary["latency_ms"], rel=1e-9)
    if mode == "lockstep":
        assert summary["timing"]["lateness_ms"] == {"count": 0}  # no deadlines to miss
    else:
        assert summary["timing"]["lateness_ms"]["count"] == summary["controller"]["ticks"]
    # an orderly end: the controller stops with the plant, never meeting a silent link; in
    # lockstep no fallback at all (on the wall clock, a loaded start-up has been seen to
    # distrust a burst of the MWD's samples for a moment: not this test's subject)
    fallbacks = [e for e in report["events"] if e["source"].endswith("/fallback")]
    assert not [e for e in fallbacks if "silent" in e["text"]]
    if mode == "lockstep":
        assert not fallbacks
    assert set(report["alarms_raised"]) <= {"stick_slip"}  # the engagement's, if any
