"""The lockstep follower against forged and corrupted ticks: only the leader's next tick,
at its period's time, moves the controller."""

from __future__ import annotations

import threading

from rigkit.process.lockstep import follow
from rigkit.transport.channel import InMemoryChannel
from rigkit.wire import ClockTick

PERIOD = 10_000_000


def _follow(payloads):
    clock: InMemoryChannel[bytes] = InMemoryChannel()
    for p in payloads:
        clock.send(p)
    stepped, resent = [], []
    stop = threading.Event()

    def step(tick):
        stepped.append(tick.seq)
        if len(stepped) == 10:
            stop.set()

    def wait_for(tick, timeout):
        return True

    stats = follow(clock, wait_for, step, resent.append, 0.01, stop, period_ns=PERIOD)
    return stepped, resent, stats


def _tick(seq, items=0):
    return ClockTick((seq + 1) * PERIOD, seq, items).encode()


def test_forged_ticks_change_nothing_and_are_counted():
    forged = [
        ClockTick(2**62, 2**64 - 1, 0).encode(),  # far ahead, and a wild sequence number
        ClockTick(2**62, 5, 50).encode(),  # the next seq, at a time the period cannot give
        ClockTick(6 * PERIOD + 1, 5, 50).encode(),  # a nanosecond off
        ClockTick(6 * PERIOD, 5, 10**9).encode(),  # announcing items that will never come
        ClockTick(6 * PERIOD, 5, 3).encode(),  # fewer items than the previous tick announced
        b"garbage",
    ]
    payloads = [_tick(k, items=10 * k) for k in range(5)] + forged
    payloads += [_tick(k, items=10 * k) for k in range(5, 10)]
    stepped, resent, stats = _follow(payloads)
    assert stepped == list(range(10))
    assert stats.invalid_ticks == 5 and stats.malformed == 1 and resent == []


def test_a_repeated_tick_is_answered_again_not_computed_again():
    payloads = [_tick(0), _tick(1), _tick(1)] + [_tick(k) for k in range(2, 10)]
    stepped, resent, stats = _follow(payloads)
    assert stepped == list(range(10)) and resent == [1] and stats.invalid_ticks == 0
