"""100 000 random CAN frames and 100 000 random Zenoh payloads at the controller.

No crash, no hang, and every item is accounted for: accepted, rejected (with a reason)
or malformed (or, for CAN, a torque/WOB frame, which the law does not use).
"""

from __future__ import annotations

import signal
import struct

import numpy as np
import pytest

from controller.config import ControllerConfig
from controller.runtime import ControllerRuntime
from controller.service_settings import LoopSettings
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.transport.links import MwdLinkSettings
from rigkit.wire import CAN_ID_BIT_SPEED, CAN_ID_LOADS, BitMeasurement, CanFrame

ITEMS = 100_000
PER_TICK = 100


@pytest.fixture(autouse=True)
def _no_hang():
    def fail(signum, frame):
        raise TimeoutError("fuzzing hung")

    previous = signal.signal(signal.SIGALRM, fail)
    signal.alarm(300)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def _runtime(transport):
    config = ControllerConfig(
        loop=LoopSettings(mode="lockstep"), mwd=MwdLinkSettings(transport=transport)
    )
    mwd: InMemoryChannel[object] = InMemoryChannel()
    commands: InMemoryChannel[bytes] = InMemoryChannel()
    runtime = ControllerRuntime(config, mwd, None, commands, TraceSink("", "fuzz"))
    return runtime, mwd, commands


def _accounted(runtime):
    core = runtime.core
    counted = runtime.malformed + runtime.loads_frames + core.accepted + sum(core.rejected.values())
    return counted + runtime.waiting_for_clock


def _drive(runtime, mwd, commands, items):
    t_ns = 0
    for start in range(0, len(items), PER_TICK):
        for item in items[start : start + PER_TICK]:
            mwd.send(item)
        t_ns += 10_000_000
        runtime.poll_inputs(t_ns)
        result = runtime.step(t_ns, start // PER_TICK)
        assert np.isfinite(result.command)
        assert 0.0 <= result.command <= 120.0
    assert commands.recv() is not None


def test_random_can_frames():
    rng = np.random.default_rng(7)
    ids = rng.choice(
        [CAN_ID_BIT_SPEED, CAN_ID_LOADS, 0x000, 0x7FF, 0x1FFFFFFF],
        size=ITEMS,
        p=[0.45, 0.25, 0.1, 0.1, 0.1],
    )
    lengths = rng.choice([8, 8, 8, 0, 3, 7, 9], size=ITEMS)
    frames = [
        CanFrame(int(i), rng.integers(0, 256, int(n), dtype=np.uint8).tobytes())
        for i, n in zip(ids, lengths, strict=True)
    ]
    runtime, mwd, commands = _runtime("can")
    _drive(runtime, mwd, commands, frames)
    assert _accounted(runtime) == ITEMS
    assert runtime.malformed > 0.3 * ITEMS
    assert sum(runtime.core.rejected.values()) > 0


def test_random_zenoh_payloads():
    rng = np.random.default_rng(8)
    payloads: list[bytes] = []
    specials = [float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 0.0, 42.0]
    for k in range(ITEMS):
        kind = k % 4
        if kind == 0:
            payloads.append(
                rng.integers(0, 256, int(rng.integers(0, 64)), dtype=np.uint8).tobytes()
            )
        elif kind == 1:
            z = float(rng.choice(specials))
            payloads.append(
                struct.pack(
                    "<4sBqIddd", b"SSMW", 1, int(rng.integers(-(2**62), 2**62)), k, z, 0.0, 0.0
                )
            )
        elif kind == 2:
            good = BitMeasurement(
                int(rng.integers(0, 10**10)), k, float(rng.normal(10, 50)), 0.0, 0.0
            ).encode()
            flip = int(rng.integers(0, len(good)))
            payloads.append(good[:flip] + bytes([good[flip] ^ 0xFF]) + good[flip + 1 :])
        else:
            payloads.append(BitMeasurement(k * 1_000_000, k, 10.0, 0.0, 0.0).encode())
    runtime, mwd, commands = _runtime("zenoh")
    _drive(runtime, mwd, commands, payloads)
    assert _accounted(runtime) == ITEMS
    assert runtime.core.rejected["non_finite"] > 0
    assert runtime.malformed > 0.2 * ITEMS
