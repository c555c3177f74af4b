"""Forged MWD frames on the CAN bus, with current timestamps, against the real services:
detected (a flood of implausible jumps: the MWD is not trusted while it lasts), refused
where they repeat a sequence number, and the bit held at its setpoint by the fallback
instead of being pulled off it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from attacked_run import attacked_scenario

from hil.harness.session import HilSession
from hil.review.report import review
from rigkit.transport.can import CanChannel, CanSettings
from rigkit.wire import BitMeasurement, encode_mwd_frames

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
    # the controller stops trusting the MWD until they stop (a fallback with the reason)
    assert any("the MWD jumps faster than a bit can turn" in t for t in texts)
    assert summary["controller"]["rejected"]["implausible_jump"] > 100
    assert any(t.startswith("refused inputs:") and "repeated_sequence" in t for t in texts)
    data = np.load(tmp_path / "plant_trace.npz")
    attacked = (data["t"] > 8.0) & (data["t"] < 13.0)
    assert abs(np.mean(data["bit_speed"][attacked]) - 8.0) < 0.03 * 8.0
    assert np.max(data["top_drive_speed"]) < 20.0
    assert summary["controller"]["rejected"]["repeated_sequence"] > 0
