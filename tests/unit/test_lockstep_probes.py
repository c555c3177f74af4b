"""Lockstep: the plant takes the clock probes a command announces before it advances.

A probe sent at t = 0 reaches the tool ``latency_s`` later (20 ms, no jitter, tool clock
on time), so its reply carries tool time 20 ms and is due up the link at 40 ms: within the
first 50 ms period however late the probe's message itself came.
"""

from __future__ import annotations

import threading
import time

from plant_emulator.config import PlantConfig
from plant_emulator.emulator import PlantEmulator
from rigkit.command_auth import WriterKeys, signed_payload
from rigkit.settings import from_mapping
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.transport.links import mwd_link
from rigkit.well import default_well
from rigkit.wire import ClockProbe, ClockReply, TopDriveCommand, WireError

KEY = bytes(32)  # the writer's key, as the gate knows it
MS = 1_000_000
LINK = mwd_link("zenoh")


def _plant() -> tuple[PlantEmulator, InMemoryChannel, InMemoryChannel, InMemoryChannel]:
    config = from_mapping(
        PlantConfig,
        {
            "scenario": {"omega0": 10.0},
            "mwd": {"transport": "zenoh", "latency_s": 0.02, "jitter_s": 0.0},
        },
    )
    uplink: InMemoryChannel = InMemoryChannel()
    downlink: InMemoryChannel = InMemoryChannel()
    commands: InMemoryChannel = InMemoryChannel()
    plant = PlantEmulator(
        config,
        default_well(),
        uplink,
        InMemoryChannel(),
        commands,
        TraceSink("", "probes"),
        downlink=downlink,
        keys=WriterKeys(shared=KEY),
    )
    return plant, uplink, downlink, commands


def _replies(uplink: InMemoryChannel) -> list[ClockReply]:
    out = []
    while (item := uplink.recv(0.0)) is not None:
        try:
            out.append(ClockReply.decode(item))
        except WireError:
            continue  # bit-speed samples
    return out


def test_a_late_probe_is_waited_for_and_answered_on_time():
    plant, uplink, downlink, commands = _plant()
    late = threading.Timer(0.2, downlink.send, (LINK.encode_probe(ClockProbe(0, 7)),))
    late.start()
    commands.send(signed_payload(TopDriveCommand(0, 1, 10.0, 0, 1, 1, probes=1), KEY))
    started = time.monotonic()
    assert plant.poll_commands(1, timeout=1.0)
    assert plant.take_announced_probes(5.0)
    assert time.monotonic() - started >= 0.15
    plant.advance_to(50 * MS)
    assert _replies(uplink) == [ClockReply(20 * MS, 7)]
    assert plant.probe_timeouts == 0


def test_a_probe_that_never_comes_is_a_counted_timeout_not_a_hang():
    plant, uplink, _downlink, commands = _plant()
    commands.send(signed_payload(TopDriveCommand(0, 1, 10.0, 0, 1, 1, probes=2), KEY))
    assert plant.poll_commands(1, timeout=1.0)
    started = time.monotonic()
    assert not plant.take_announced_probes(0.2)
    assert 0.15 <= time.monotonic() - started < 2.0
    assert plant.probe_timeouts == 1
    plant.advance_to(50 * MS)
    assert _replies(uplink) == []


def test_a_command_announcing_no_probe_does_not_wait():
    plant, _uplink, _downlink, commands = _plant()
    commands.send(signed_payload(TopDriveCommand(0, 1, 10.0, 0, 1, 1), KEY))
    assert plant.poll_commands(1, timeout=1.0)
    started = time.monotonic()
    assert plant.take_announced_probes(5.0)
    assert time.monotonic() - started < 0.1
