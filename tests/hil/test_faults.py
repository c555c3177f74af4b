"""Faults against the real processes: bad links, bad frames, dying peers, restarts."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import struct
import time
from pathlib import Path

import numpy as np
import pytest

from hil.harness.session import HilSession, run_hil
from hil.review.report import review
from hil.scenarios.scenario import scenario_from_mapping
from rigkit.transport.can import CanChannel, CanSettings
from rigkit.transport.zenoh import ZenohSession, ZenohSettings
from rigkit.wire import (
    CAN_ID_BIT_SPEED,
    KEY_COMMAND,
    KEY_SURFACE,
    BitMeasurement,
    CanFrame,
    encode_mwd_frames,
)


def _scenario(mode="lockstep", duration=20.0, **sections):
    data = {
        "scenario": {"omega0": 10.0, "duration_s": duration},
        "law": {"mode": "product", "setpoint": 8.0},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
        "loop": {"rate_hz": 100.0, "mode": mode},
    }
    for k, v in sections.items():
        data.setdefault(k, {}).update(v)
    return scenario_from_mapping(data, "fault")


def _outside_client(endpoint, seconds):
    """Runs the client of docs/wire.md as written (its endpoint replaced) for ``seconds``;
    the message names it decoded."""
    docs = Path(__file__).resolve().parents[2] / "docs" / "wire.md"
    block = docs.read_text().split("```python\n", 1)[1].split("```", 1)[0]
    assert 'ENDPOINT = "tcp/127.0.0.1:7447"' in block
    decoded = []
    space = {"print": decoded.append}
    exec(block.replace("tcp/127.0.0.1:7447", endpoint, 1), space)
    time.sleep(seconds)
    space["subscriber"].undeclare()
    space["session"].close()
    return {item["message"] for item in decoded}


def _events(out):
    report, _ = review(out)
    return [e["text"] for e in report["events"]]


@pytest.mark.process
def test_latency_jitter_dropouts_and_bursts(tmp_path):
    s = run_hil(
        _scenario(
            mwd={
                "latency_s": 0.3,
                "jitter_s": 0.02,
                "dropout": 0.3,
                "burst_probability": 0.01,
                "burst_length": 20,
            }
        ),
        "can",
        tmp_path,
    )
    assert s["plant"]["mwd_lost"] > 0.25 * s["plant"]["mwd_sampled"]
    assert s["stick_slip"] is False
    assert s["bit_speed_mean"] == pytest.approx(8.0, rel=0.03)
    assert s["latency_ms"]["p50"] == pytest.approx(300.0, abs=25.0)


@pytest.mark.process
def test_latency_beyond_tau_falls_back_and_reports_it(tmp_path):
    s = run_hil(_scenario(mwd={"latency_s": 0.5}), "can", tmp_path)
    sources = s["controller"]["sources"]
    assert sources["feedback"] == 0 and sources["extrapolated"] == 0
    assert s["controller"]["accepted"] > 0.9 * s["plant"]["mwd_sampled"]
    assert s["controller"]["ticks"] == s["plant"]["ticks"]


@pytest.mark.process
def test_reordered_and_duplicated_frames(tmp_path):
    s = run_hil(
        _scenario(
            mwd={"jitter_s": 0.02},
            faults={"reorder": 0.1, "duplicate": 0.1, "drop": 0.05, "seed": 3},
        ),
        "can",
        tmp_path,
    )
    faults = s["plant"]["link_faults"]
    assert faults["reordered"] > 100 and faults["duplicated"] > 100
    # a duplicate repeats its sequence number; late frames are kept, and counted
    assert s["controller"]["rejected"]["repeated_sequence"] > 100
    stats = json.loads((tmp_path / "controller_stats.json").read_text())
    assert stats["mwd_sequence"]["reordered"] > 50
    assert s["stick_slip"] is False
    assert s["bit_speed_mean"] == pytest.approx(8.0, rel=0.03)


@pytest.mark.network
@pytest.mark.process
def test_malformed_frames_and_payloads_are_counted(tmp_path):
    with HilSession(_scenario("realtime", 10.0), "can", tmp_path) as run:
        can = CanChannel(CanSettings("remote", f"ws://127.0.0.1:{run.layout.can_port}/"))
        zenoh = ZenohSession(
            ZenohSettings(
                connect=[
                    f"tcp/127.0.0.1:{run.layout.zenoh_port}",
                    f"tcp/127.0.0.1:{run.layout.controller_zenoh_port}",
                ]
            )
        )
        surface = zenoh.channel(KEY_SURFACE, subscribe=False)
        commands = zenoh.channel(KEY_COMMAND, subscribe=False)
        rng = np.random.default_rng(0)
        sent_can = 0
        try:
            run.wait_for_log("controller", "feedback engaged")
            for i in range(300):
                can.send(CanFrame(CAN_ID_BIT_SPEED, bytes(rng.integers(0, 256, 5, np.uint8))))
                can.send(CanFrame(0x3FF, bytes(8)))  # unknown id
                can.send(encode_mwd_frames(BitMeasurement(0, i, 1e6, 0, 0))[0])  # out of range
                sent_can += 3
                surface.send(struct.pack("<4sBqddd", b"SSSF", 1, 0, math.nan, 0.0, 0.0))
                commands.send(struct.pack("<4sBqQdB", b"SSCM", 1, 0, 0, math.nan, 0))
                commands.send(b"garbage")
                time.sleep(0.005)  # a flood paced as a bus would carry it
            run.wait_run_time(8.0)  # the law holds on through what came
        finally:
            can.close()
            surface.close()
            commands.close()
            zenoh.close()
        s = run.finish()
    c = s["controller"]
    assert c["malformed"] >= 2 * 300 + 300  # frames with bad DLC, unknown ids, NaN surface
    assert c["rejected"]["out_of_range"] >= 300
    assert s["plant"]["malformed_commands"] >= 600
    assert s["stick_slip"] is False


@pytest.mark.process
def test_can_server_dies_and_comes_back(tmp_path):
    with HilSession(_scenario("realtime", 30.0), "can", tmp_path) as run:
        seen = run.wait_for_log("controller", "feedback engaged")
        run.wait_run_time(4.0)
        run.kill("can-server")
        seen = run.wait_for_log("controller", "fallback", start=seen)
        run.start("can-server")
        run.wait_for_log("controller", "feedback recovered", start=seen)
        recovered = time.monotonic() - run.ready_at
        run.wait_run_time(recovered + 3.0)
        s = run.finish()
    events = _events(tmp_path)
    assert any(e.startswith("fallback") and "link silent" in e for e in events)
    assert "feedback recovered" in events
    data = np.load(tmp_path / "plant_trace.npz")
    assert np.all(data["bit_speed"][data["t"] > recovered + 1.0] > 4.0)
    assert s["controller"]["accepted"] > 0


@pytest.mark.process
def test_plant_killed_and_restarted_over_zenoh(tmp_path):
    with HilSession(_scenario("realtime", 30.0), "zenoh", tmp_path) as run:
        run.wait_for_log("controller", "feedback engaged")
        heard = _outside_client(run.endpoints["zenoh"], seconds=2.0)
        run.wait_run_time(4.0)
        run.restart("plant")
        restarted = time.monotonic() - run.ready_at  # the new plant's t = 0
        seen = run.wait_for_log("controller", "fallback")
        run.wait_for_log("controller", "feedback recovered", start=seen)
        run.wait_run_time(restarted + 8.0)  # the restarted plant's last half settled
        s = run.finish()
    # the outside client of docs/wire.md, as written, on the endpoint the run names
    assert {"BitMeasurement", "SurfaceSample", "TopDriveCommand", "json"} <= heard
    events = _events(tmp_path)
    assert any(e.startswith("fallback") for e in events)
    assert "feedback recovered" in events
    # the restarted plant's own run: the bit engaged again and the controller caught it
    assert s["stick_slip"] is False


@pytest.mark.process
def test_controller_restart_does_not_kick_the_top_drive(tmp_path):
    # killed once the integral action has settled (about 10 s in): a kick is then not
    # hidden in, or confused with, the loop's own approach; stopped well before the
    # scenario's end.  The deadman waits 10 s: a restart slowed by a loaded machine past
    # the default 2 s would otherwise meet the deadman's ramp, which is not a kick
    # (test_top_drive_writer.py has the deadman)
    scenario = _scenario("realtime", 30.0, gateway={"deadman_s": 10.0})
    with HilSession(scenario, "can", tmp_path) as run:
        run.wait_for_log("controller", "feedback engaged")
        run.wait_run_time(12.0)
        killed_at = time.monotonic() - run.ready_at
        run.restart("controller")
        run.wait_for_log("controller", "feedback engaged")  # the new controller's
        run.wait_run_time(killed_at + 5.0)
        run.finish()
    data = np.load(tmp_path / "plant_trace.npz")
    t, omega, z = data["t"], data["top_drive_speed"], data["bit_speed"]
    before = omega[(t > killed_at - 1.0) & (t < killed_at - 0.5)].mean()
    around = omega[(t > killed_at - 0.5) & (t < killed_at + 4.0)]
    assert np.max(np.abs(around - before)) < 1.0
    assert np.all(z[t > killed_at - 1.0] > 6.0)


@pytest.mark.process
def test_sigterm_mid_run_leaves_complete_traces(tmp_path):
    with HilSession(_scenario("realtime", 60.0), "zenoh", tmp_path) as run:
        run.wait_for_log("controller", "feedback engaged")
        s = run.finish()  # SIGTERM long before the scenario's end
    report, contents = review(tmp_path)
    assert report["ticks"] == s["controller"]["ticks"]
    for process in ("plant", "controller"):
        assert s[process]["trace"] == {
            "files": [str(tmp_path / f"{process}.rrd")],
            "blocks_failed": 0,
        }
    assert len(contents.series["plant/bit_speed"][0]) == s["plant"]["steps"] + 1
    data = np.load(tmp_path / "plant_trace.npz")
    t_ns, z = contents.series["plant/bit_speed"]
    assert np.array_equal(z, data["bit_speed"])
    assert np.allclose((t_ns - t_ns[0]) * 1e-9, data["t"], atol=1e-6)
    _, y = contents.series["plant/axial_y"]
    assert np.array_equal(y, data["axial_y"])
    # the same samples on two time bases (the trace's epoch, the run's 0): the same window
    for key in ("bit_speed_min", "bit_speed_max", "axial_p2p", "stick_fraction"):
        assert report[key] == pytest.approx(s[key], rel=1e-12), key


@pytest.mark.process
def test_a_stop_request_while_the_service_exits_by_itself_is_still_a_clean_exit(tmp_path):
    # the lockstep plant ends by itself; SIGTERMs keep arriving while it shuts down
    with HilSession(_scenario("lockstep", 2.0), "zenoh", tmp_path) as run:
        plant = run.services["plant"]
        plant.wait_for_line("DONE", 60.0)
        while plant.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(plant.process.pid, signal.SIGTERM)
            time.sleep(0.0005)
        assert plant.process.returncode == 0
        assert json.loads((tmp_path / "plant_stats.json").read_text())["steps"] > 0
