"""Forged tool-clock replies on the CAN bus, against the real services: a peer that
answers every clock probe it sees, first and 255 ms behind the tool's clock.  Each forged
reply would put the MWD's samples in the future: refused and said, the probe left to the
tool's own answer (a forged reply that got past that would be a second answer to its
probe, and both would go); the estimate stays the tool's, the bit's feedback is kept
throughout, and nothing is left to recover from once the forger stops."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from attacked_run import attacked_scenario, bus_attack, frames_heard

from hil.harness.session import HilSession
from hil.review.report import review
from rigkit.transport.can import CanChannel
from rigkit.wire import DecodedClock, encode_clock_frame

pytestmark = [pytest.mark.process]

FORGED_OFFSET_NS = -255_000_000


def _forge_replies(bus: CanChannel, stop: threading.Event, sent: list[int]) -> None:
    """Answer every probe on the bus at once, with a tool time 255 ms behind ours."""
    for decoded in frames_heard(bus, stop):
        if isinstance(decoded, DecodedClock) and decoded.controller:
            now = time.monotonic_ns() + FORGED_OFFSET_NS
            bus.send(encode_clock_frame(now, decoded.probe_id, controller=False))
            sent.append(decoded.probe_id)


def test_forged_clock_replies_are_dropped_and_the_feedback_kept(tmp_path):
    scenario = attacked_scenario("forged-clock", 22.0)
    with HilSession(scenario, "can", tmp_path) as run:
        sent = bus_attack(run, _forge_replies)
        summary = run.finish()
    stats = json.loads((tmp_path / "controller_stats.json").read_text())
    clock = stats["tool_clock"]
    # a probe a second for 8 s, besides the probes queued on the bus before the forger
    # listened: those it answers too late to be anything but unmatched
    refused = clock["replies_acausal"] + clock["replies_conflicting"]
    assert clock["replies_acausal"] >= 6 and clock["steps"] == 0
    assert refused + clock["replies_unmatched"] >= len(sent)
    assert clock["reliable"] and abs(clock["offset_estimate_s"]) < 0.01
    assert stats["rejected"]["future"] == 0 and stats["rejected"]["too_old"] < 10
    events = review(tmp_path)[0]["events"]
    texts = [e["text"] for e in events]
    assert sum("in the future: a forged reply" in t for t in texts) == 1
    # the links' start-up alarms aside, nothing lost the bit's feedback or its clock
    later = [e["text"] for e in events if e["t_s"] > 6.0]
    assert not any("MWD link silent" in t or "clock is not yet known" in t for t in later)
    data = np.load(tmp_path / "plant_trace.npz")
    attacked = (data["t"] > 7.0) & (data["t"] < 20.0)
    assert abs(np.mean(data["bit_speed"][attacked]) - 8.0) < 0.03 * 8.0
    assert summary["stick_slip"] is False
