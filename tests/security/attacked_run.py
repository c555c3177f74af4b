"""What the attacks share: the run they are made against (the product law at 8 rad/s from
10, the MWD at 200 Hz with 30 ms of latency, the loop at 100 Hz in realtime), an
attacker's ear on the CAN bus, and a wait for the status a change shows in."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from hil.harness.session import HilSession
from hil.scenarios.scenario import Scenario, scenario_from_mapping
from rigkit.transport.can import CanChannel, CanSettings
from rigkit.transport.channel import Channel
from rigkit.wire import LEASE_HELD, TopDriveLease, WireError, decode_mwd_frame


def attacked_scenario(name: str, duration_s: float) -> Scenario:
    return scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": duration_s},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.03},
            "loop": {"rate_hz": 100.0, "mode": "realtime"},
        },
        name,
    )


def frames_heard(bus: CanChannel, stop: threading.Event) -> Iterator[object]:
    """Every MWD frame an attacker on the bus hears, decoded, until ``stop``."""
    while not stop.is_set():
        frame = bus.recv(0.05)
        if frame is None:
            continue
        try:
            yield decode_mwd_frame(frame)
        except WireError:
            continue


def status_showing(status: Channel[bytes], request: float, timeout_s: float = 5.0):
    """The first controller status on ``status`` with this requested bit speed, or None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        payload = status.recv(0.5)
        if payload is not None and json.loads(payload)["setpoint_request"] == request:
            return json.loads(payload)
    return None


def bus_attack(run: HilSession, attack, start_s: float = 6.0, end_s: float = 14.0) -> list:
    """``attack(bus, stop, sent)`` on the run's CAN bus from ``start_s`` to ``end_s`` of
    the run (the estimate reliable and the loop settled by 6 s); what it sent."""
    bus = CanChannel(CanSettings("remote", f"ws://127.0.0.1:{run.layout.can_port}/"))
    stop, sent = threading.Event(), []
    run.wait_run_time(start_s)
    forger = threading.Thread(target=attack, args=(bus, stop, sent))
    forger.start()
    run.wait_run_time(end_s)
    stop.set()
    forger.join()
    bus.close()
    return sent


def operator_record(out: Path, shown: dict | None) -> tuple[dict, str]:
    """After a run whose status ``shown`` the driller's change: still engaged and active;
    the controller's operator counts and its log."""
    assert shown is not None and shown["engaged"] is True and shown["state"] == "active"
    stats = json.loads((out / "controller_stats.json").read_text())
    return stats["operator"], (out / "controller.log").read_text()


def held_lease(heard, timeout_s: float) -> TopDriveLease:
    """The first lease the gateway publishes with writer 1 holding the drive, as an
    attacker listening on the lease key would wait for it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        payload = heard.recv(1.0)
        if payload is None:
            continue
        lease = TopDriveLease.decode(payload)
        if lease.state == LEASE_HELD and lease.writer == 1:
            return lease
    raise AssertionError(f"writer 1 held no lease within {timeout_s} s")
