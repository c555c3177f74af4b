"""Sensing as rigs have it: the surface observer, fused mud pulse, the tool's own clock,
profiles, and a CAN log replayed into the controller.  Every run is the virtual HIL loop:
the real controller runtime and plant emulator over the link's own encoding."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import can
import numpy as np
import pytest

from controller.config import ControllerConfig
from controller.laws.settings import LawSettings
from controller.runtime import ControllerRuntime
from controller.service_settings import LoopSettings
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import scenario_from_mapping
from plant_emulator.mwd import MwdSettings, MwdTool
from rigkit.settings import SettingsError, from_mapping
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.well import default_well
from rigkit.wire import BitMeasurement, CanFrame, encode_mwd_frames

C = default_well().constants()
WIRED = {"sample_rate_hz": 200.0, "latency_s": 0.03, "jitter_s": 0.005}  # wired pipe, jittery


def _run(law=None, mwd=None, surface=None, clock=None, duration=60.0, setpoint=5.0, **kw):
    data = {
        "scenario": {"omega0": 10.0, "duration_s": duration},
        "law": {"mode": "product", "setpoint": setpoint, **(law or {})},
        "mwd": {**({} if "profile" in (mwd or {}) else WIRED), **(mwd or {})},
        "surface": surface or {},
        "clock": clock or {},
        "loop": {"rate_hz": 200.0},
    }
    return run_virtual(scenario_from_mapping(data, "test"), kw.get("transport", "can"))


def _holds(run, setpoint, within):
    t, z = run.records["t"], run.records["bit_speed"]
    tail = t > t[-1] / 2
    assert np.all(z[tail] > 0.1), "stick-slip"
    assert np.mean(z[tail]) == pytest.approx(setpoint, rel=within)


SLOW = pytest.mark.slow  # the estimate's errors: the full tier


@pytest.mark.parametrize(
    ("setpoint", "observer"),
    [
        (5.0, {}),
        pytest.param(8.0, {}, marks=SLOW),
        *(
            pytest.param(z, off, marks=SLOW)
            for z in (5.0, 8.0)
            for off in (
                {"impedance": 1.1 * C.impedance},
                {"impedance": 0.9 * C.impedance},
                {"tau": 1.1 * C.tau},
                {"tau": 0.9 * C.tau},
            )
        ),
    ],
)
def test_surface_sensing_holds_the_request_with_no_downhole_data(setpoint, observer):
    run = _run(law={"sensing": "surface", **observer}, mwd={"profile": "none"}, setpoint=setpoint)
    _holds(run, setpoint, 0.01)
    assert run.controller.core.accepted == 0  # nothing came from downhole
    assert run.summary["mwd_clock_offset_estimate_s"] is None
    assert run.summary["sensing"] == "surface" and run.summary["mwd_profile"] == "none"


def test_fused_with_mud_pulse_removes_the_observer_bias():
    """A string-top speed sensor 0.1 rad/s high biases the observer 2 % at 5 rad/s;
    a mud-pulse value every 2-10 s, 3-20 s late, brings it back within 0.5 %."""
    biased = {"speed_bias_rad_s": 0.1}
    alone = _run(law={"sensing": "surface"}, mwd={"profile": "none"}, surface=biased)
    mean = np.mean(alone.records["bit_speed"][alone.records["t"] > 30.0])
    assert mean / 5.0 - 1.0 == pytest.approx(-0.02, abs=0.002)
    fused = _run(
        law={"sensing": "fused"},
        mwd={"profile": "mud_pulse", "clock_offset_s": 1.0},
        surface=biased,
        clock={"link_latency_s": 3.0},
    )
    _holds(fused, 5.0, 0.005)
    assert fused.controller.core.bias == pytest.approx(-0.1, abs=0.05)
    assert fused.summary["mwd_profile"] == "mud_pulse"


@pytest.mark.parametrize(
    ("mwd", "duration"),
    [
        ({"clock_offset_s": 1.0}, 60.0),
        pytest.param({"clock_offset_s": -1.0}, 60.0, marks=SLOW),
        pytest.param({"clock_drift_ppm": 100.0}, 200.0, marks=SLOW),  # 20 ms by the end
    ],
)
def test_the_tool_clock_is_estimated_within_5_ms(mwd, duration):
    run = _run(mwd=mwd, duration=duration, transport="zenoh" if duration > 100 else "can")
    _holds(run, 5.0, 0.01)
    tool = MwdTool(from_mapping(MwdSettings, {**mwd}, "mwd"))
    end_ns = round(run.records["t"][-1] * 1e9)
    truth = (tool.tool_ns(end_ns) - end_ns) * 1e-9
    assert run.summary["mwd_clock_offset_estimate_s"] == pytest.approx(truth, abs=0.005)
    assert run.summary["mwd_clock_method"] == "two_way"


def test_a_300_ms_step_of_the_tool_clock_raises_an_event_and_is_followed():
    run = _run(mwd={"clock_step_s": 0.3, "clock_step_at_s": 30.0})
    steps = [(t, e) for t, e in run.events if "tool clock stepped" in e]
    assert len(steps) == 1 and 30.0 < steps[0][0] < 35.0
    jump_ms = float(steps[0][1].split("by ")[1].split(" ms")[0])
    assert jump_ms == pytest.approx(300.0, abs=5.0)
    assert run.summary["mwd_clock_offset_estimate_s"] == pytest.approx(0.3, abs=0.005)
    _holds(run, 5.0, 0.01)


@pytest.mark.parametrize("sensing", ["mwd", "surface", "fused"])
def test_no_sensing_mode_feeds_a_value_older_or_newer_than_it_claims(sensing):
    """Each tick the controller says which instant its z is the bit's (t - tau + lead, or
    earlier for the smoothed observer); the lag that best aligns its z with the plant's
    bit speed at those instants is zero, to a sample, with the tool's clock 0.7 s off."""
    run = _run(law={"sensing": sensing}, mwd={"clock_offset_s": 0.7}, duration=30.0)
    ticks = run.ticks
    t, z = run.records["t"], run.records["bit_speed"]
    keep = (ticks[:, 0] > 2.0) & np.isfinite(ticks[:, 2])
    claimed = ticks[keep, 5]
    assert np.all(claimed <= ticks[keep, 0] - C.tau + 0.5 / 200.0 + 1e-9)  # never newer
    lags = np.arange(-0.05, 0.0501, 0.0025)
    misfit = [np.mean((ticks[keep, 2] - np.interp(claimed + lag, t, z)) ** 2) for lag in lags]
    best = lags[int(np.argmin(misfit))]
    assert abs(best) <= 0.006, f"{sensing}: off by {best * 1e3:.1f} ms"


@pytest.mark.parametrize("plausibility", [3.0, 0.0], ids=["surface-sensing", "no-observer"])
def test_a_tool_stuck_at_one_value_is_an_event_and_surface_sensing_or_a_fallback(plausibility):
    """With the plausibility check's observer (the default) the law reads surface sensing
    in place of the stuck tool and keeps the request; without it, feedback ends."""
    seq = iter(range(10**6))

    def stuck_tool(t_ns, channel):
        if t_ns > 20_000_000_000:  # from 20 s the tool repeats 5 rad/s whatever the bit does
            while channel.recv(0.0) is not None:
                pass
            sample = BitMeasurement(t_ns - 30_000_000, next(seq), 5.0, 0.0, 0.0)
            channel.send(encode_mwd_frames(sample)[0])

    data = {
        "scenario": {"omega0": 10.0, "duration_s": 40.0, "disturbance": 3.0},
        "law": {"mode": "product", "setpoint": 5.0},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.03},
        "clock": {"method": "none"},
        "loop": {"rate_hz": 200.0},
        "safety": {"mwd_plausibility_rad_s": plausibility},
    }
    run = run_virtual(scenario_from_mapping(data, "t"), "can", tamper=stuck_tool)
    core = run.controller.core
    if plausibility:
        said = "bit speed from surface sensing: the MWD repeats one value while the surface"
        assert any(e.startswith(said) for _, e in run.events)
        assert core.source_counts["fallback"] == 0
        assert core.counters()["surface_sensing_s"] > 15.0  # of the 20 s stuck
        bit = run.records["bit_speed"][run.records["t"] > 25.0]
        assert abs(np.mean(bit) - 5.0) < 0.05 * 5.0
    else:
        assert any("tool stuck" in e for _, e in run.events)
        assert core.source_counts["fallback"] > 0


def test_profiles_by_name_with_keys_overridden():
    mud = from_mapping(MwdSettings, {"profile": "mud_pulse", "latency_s": 5.0}, "mwd")
    assert mud.latency_s == 5.0 and mud.quantum_rad_s == 0.1 and mud.in_order
    tool = MwdTool(from_mapping(MwdSettings, {"profile": "mud_pulse", "dropout": 0.0}, "mwd"))
    for k in range(0, 120_000):  # 120 s on a 1 ms grid
        tool.observe(k * 1_000_000, 5.0 + 0.01 * math.sin(k * 1e-3), 0.0, 0.0)
    arrivals = [(m.t_ns, t) for t in range(0, 160_000_000_000, 100_000_000) for m in tool.due(t)]
    taken = np.array([a for a, _ in arrivals]) * 1e-9
    late = np.array([t - a for a, t in arrivals]) * 1e-9
    assert np.all(np.diff(taken) >= 1.9) and np.all(np.diff(taken) <= 10.1)
    assert late.min() >= 2.9 and late.max() <= 20.2
    assert np.all(np.diff([t for _, t in arrivals]) >= 0)  # in order
    memory = MwdTool(from_mapping(MwdSettings, {"profile": "memory"}, "mwd"))
    for k in range(1000):
        memory.observe(k * 1_000_000, 5.0, 0.0, 0.0)
    assert memory.due(10**12) == [] and len(memory.log) == 200  # 200 Hz on the tool
    with pytest.raises(SettingsError, match=r"mwd\.profile: one of"):
        from_mapping(MwdSettings, {"profile": "smoke_signals"}, "mwd")
    with pytest.raises(SettingsError, match=r"mwd\.latency_s: must lie in \[0, 120\]"):
        from_mapping(MwdSettings, {"profile": "mud_pulse", "latency_s": 600.0}, "mwd")


@pytest.mark.parametrize(
    ("law", "message"),
    [
        ({"sensing": "telepathy"}, "law.sensing: one of"),
        ({"sensing": "surface", "impedance": 2.0 * C.impedance}, "law.impedance:"),
        ({"sensing": "fused", "tau": 0.5 * C.tau}, "law.tau:"),
    ],
)
def test_bad_sensing_settings_are_one_line(law, message):
    """Refused at load, or where the law meets the well it is told (the service's start)."""
    with pytest.raises(SettingsError, match=message.replace(".", r"\.")):
        config = from_mapping(ControllerConfig, {"law": {"mode": "product", **law}})
        config.law.build(config.safety)


@pytest.mark.process
def test_simulate_scenario_is_the_offline_twin_with_the_contract_keys(tmp_path):
    scenario = tmp_path / "mud.toml"
    scenario.write_text(
        '[scenario]\nomega0 = 10.0\nduration_s = 30.0\n[law]\nmode = "product"\n'
        'setpoint = 5.0\nsensing = "surface"\n[mwd]\nprofile = "none"\n[loop]\nrate_hz = 200.0\n'
    )
    done = subprocess.run(
        [sys.executable, "-m", "hil.cli", "simulate", "--scenario", str(scenario)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert (summary["sensing"], summary["mwd_profile"]) == ("surface", "none")
    assert summary["mwd_clock_offset_estimate_s"] is None
    assert summary["stick_fraction"] == 0.0
    bad = tmp_path / "bad.toml"
    bad.write_text('[mwd]\nprofile = "carrier_pigeon"\n')
    done = subprocess.run(
        [sys.executable, "-m", "hil.cli", "simulate", "--scenario", str(bad)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and "mwd.profile" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_recorded_can_log_replays_into_the_controller_and_is_used(tmp_path):
    """The MWD frames of a run, written to ASC by python-can, read back and fed to a fresh
    controller an hour later: its clock cannot be asked, so the one-way estimate places
    the tool's stamps, and the samples drive the law."""
    log = tmp_path / "mwd.asc"
    frames: list[tuple[int, CanFrame]] = []

    def record(t_ns, channel):
        pending = []
        while (item := channel.recv(0.0)) is not None:
            pending.append(item)
        for item in pending:
            frames.append((t_ns, item))
            channel.send(item)

    data = {
        "scenario": {"omega0": 10.0, "duration_s": 10.0},
        "law": {"mode": "paper", "setpoint": 30.0},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.03},
        "loop": {"rate_hz": 200.0},
    }
    run_virtual(scenario_from_mapping(data, "t"), "can", tamper=record)
    with can.ASCWriter(str(log)) as writer:
        for t_ns, f in frames:
            writer.on_message_received(
                can.Message(
                    timestamp=t_ns * 1e-9,
                    arbitration_id=f.arbitration_id,
                    data=f.data,
                    is_extended_id=False,
                )
            )
    config = ControllerConfig(
        law=LawSettings(mode="paper", setpoint=30.0), loop=LoopSettings(mode="lockstep")
    )
    mwd: InMemoryChannel[object] = InMemoryChannel()
    commands: InMemoryChannel[bytes] = InMemoryChannel()
    runtime = ControllerRuntime(config, mwd, None, commands, TraceSink("", "replay"))
    later = 3600 * 10**9
    replayed = [m for m in can.LogReader(str(log)) if m.arbitration_id in (0x101, 0x102)]
    assert len(replayed) > 1500
    t_ns, i, seq = later, 0, 0
    while i < len(replayed):
        t_ns += 5_000_000
        while i < len(replayed) and later + round(replayed[i].timestamp * 1e9) <= t_ns:
            mwd.send(CanFrame(replayed[i].arbitration_id, bytes(replayed[i].data)))
            i += 1
        runtime.poll_inputs(t_ns)
        runtime.step(t_ns, seq)
        seq += 1
    stats = runtime.stats()
    assert stats["tool_clock"]["method"] == "one_way"
    assert stats["accepted"] > 0.9 * sum(1 for m in replayed if m.arbitration_id == 0x101)
    assert stats["rejected"]["too_old"] == 0
    assert stats["sources"]["feedback"] > 0
