"""Forged MWD frames on the CAN bus, with current timestamps, against the real services:
detected (a flood of implausible jumps: the MWD is not trusted while it lasts, the law
reads surface sensing instead), refused where they repeat a sequence number, and the bit
held at its setpoint instead of being pulled off it."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from attacked_run import attacked_scenario, bus_attack, frames_heard

from hil.harness.session import HilSession
from hil.review.report import review
from rigkit.transport.can import CanChannel, CanSettings
from rigkit.wire import (
    BitMeasurement,
    DecodedBitSpeed,
    encode_mwd_frames,
)

pytestmark = [pytest.mark.process]


def test_forged_downhole_data_is_detected_on_the_bus(tmp_path):
    scenario = attacked_scenario("forged", 20.0)
    with HilSession(scenario, "can", tmp_path) as run:
        bus = CanChannel(CanSettings("remote", f"ws://127.0.0.1:{run.layout.can_port}/"))
        time.sleep(6.0)
        rng = np.random.default_rng(1)
        deadline = time.monotonic() + 8.0
        try:
            while time.monotonic() < deadline:
                now = time.monotonic_ns() - 30_000_000  # stamped like the tool's own
                forged = BitMeasurement(now, int(rng.integers(0, 256)), 16.0, 0.0, 0.0)
                bus.send(encode_mwd_frames(forged)[0])
                time.sleep(0.005)
        finally:
            bus.close()
        time.sleep(3.0)
        summary = run.finish()
    texts = [e["text"] for e in review(tmp_path)[0]["events"]]
    # detected: the forged values jump too far from the real ones, one after another, and
    # the controller reads surface sensing instead of the MWD until they stop
    jumps = "bit speed from surface sensing: the MWD jumps faster than a bit can turn"
    assert any(t.startswith(jumps) for t in texts)
    assert any(t.startswith("bit speed from the MWD again") for t in texts)
    assert summary["controller"]["rejected"]["implausible_jump"] > 100
    assert any(t.startswith("refused inputs:") and "repeated_sequence" in t for t in texts)
    data = np.load(tmp_path / "plant_trace.npz")
    attacked = (data["t"] > 8.0) & (data["t"] < 13.0)
    assert abs(np.mean(data["bit_speed"][attacked]) - 8.0) < 0.03 * 8.0
    assert np.max(data["top_drive_speed"]) < 20.0
    assert summary["controller"]["rejected"]["repeated_sequence"] > 0


def _shadow(bus: CanChannel, stop: threading.Event, sent: list[int]) -> None:
    """Each real bit-speed frame followed by a copy 2.5 rad/s faster, its sequence 128
    ahead: within the per-sample tolerance, never a repeated number."""
    ours: set[int] = set()
    for real in frames_heard(bus, stop):
        if not isinstance(real, DecodedBitSpeed) or real.timestamp_us in ours:
            continue  # not a bit speed, or our own copy heard back
        ours.add(real.timestamp_us + 1)
        forged = BitMeasurement(
            (real.timestamp_us + 1) * 1000, real.seq + 128, real.bit_speed + 2.5, 0, 0
        )
        bus.send(encode_mwd_frames(forged, with_loads=False)[0])
        sent.append(real.seq)


def test_a_shadow_stream_a_little_above_the_real_one_is_caught_against_the_surface(tmp_path):
    """The security review's shadow: each sample within the 3 rad/s plausibility band, so
    no single one is refused by it, yet the law would pull the bit 11.6 % off its setpoint.
    On average the MWD is 1.25 rad/s above the surface's steady bit: suspect, an event
    with the reason and an alarm, and the law reads surface sensing instead: the bit stays
    at its setpoint."""
    with HilSession(attacked_scenario("shadow", 20.0), "can", tmp_path) as run:
        sent = bus_attack(run, _shadow)
        summary = run.finish()
    assert len(sent) > 500
    texts = [e["text"] for e in review(tmp_path)[0]["events"]]
    # caught by whichever check sees it first: the average against the surface, or the
    # copies' 2.5 rad/s within a millisecond of the real samples (a jump no bit can make)
    reasons = (
        "the MWD contradicts the surface signals (forged or faulty samples)",
        "the MWD jumps faster than a bit can turn (forged or faulty samples)",
    )
    said = "bit speed from surface sensing: "
    assert any(t.startswith(said) and t.endswith(reasons) for t in texts)
    assert any(t.startswith("alarm raised: mwd_distrusted") for t in texts)
    data = np.load(tmp_path / "plant_trace.npz")
    attacked = (data["t"] > 8.0) & (data["t"] < 14.0)
    assert abs(np.mean(data["bit_speed"][attacked]) - 8.0) < 0.03 * 8.0
    assert np.max(data["top_drive_speed"]) < 20.0
    stats = json.loads((tmp_path / "controller_stats.json").read_text())
    assert stats["mwd_plausibility"]["checked"] > 100 and summary["stick_slip"] is False
