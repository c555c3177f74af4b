"""The lockstep handshake, both halves: the plant leads virtual time, the controller follows.

Per control period the plant advances one period, sends what its MWD tool has delivered
and a surface sample (its newest step, taken after the previous tick), then publishes a
:class:`~rigkit.wire.ClockTick` carrying the time, the tick's sequence number and how
many MWD items it has put on the wire so far; it waits for the controller's command for
that tick, re-sending the surface sample and the tick every ``retry_s`` and holding the
last command after ``timeout_s``.

The controller takes a tick only if it is the next one, at the time the leader's period
puts it (``t_ns = (seq + 1) * period``) and announcing no fewer MWD items than the last
(a repeat is answered with the command already computed for it; anything else, a forged
or corrupted tick among them, is counted as an invalid tick and changes nothing), waits until
the announced MWD items and the tick's surface sample have arrived (or
``sync_timeout_s``), then computes.  Waiting for the surface sample as for the MWD items
is what makes a lockstep run reproducible: the two travel on different keys, and the
first surface samples may be published before the controller's subscription is matched
(hence the re-send, which is idempotent: the same sample again).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from rigkit.events import DecadeReport
from rigkit.transport.channel import Channel
from rigkit.wire import ClockTick, WireError

log = logging.getLogger(__name__)


@dataclass
class LeaderStats:
    ticks: int = 0
    command_timeouts: int = 0
    tick_retries: int = 0

    def as_dict(self) -> dict[str, int]:
        return {
            "ticks": self.ticks,
            "command_timeouts": self.command_timeouts,
            "tick_retries": self.tick_retries,
        }


def lead(
    period_ns: int,
    end_ns: int,
    advance: Callable[[int], int],
    republish: Callable[[], None],
    clock: Channel[bytes],
    answered: Callable[[int, float], bool],
    retry_s: float,
    timeout_s: float,
    stop: threading.Event,
    each_tick: Callable[[], None] = lambda: None,
) -> LeaderStats:
    """The plant's half: ``advance(t_ns) -> mwd_items_sent`` (surface sample included);
    ``republish()`` sends the tick's surface sample again; ``answered(seq, timeout) -> bool``
    once the command for ``seq`` has been applied."""
    stats = LeaderStats()
    t_ns = 0
    while t_ns < end_ns and not stop.is_set():
        t_ns += period_ns
        tick = ClockTick(t_ns, stats.ticks, advance(t_ns)).encode()
        done, attempts = False, 0
        give_up = time.monotonic() + timeout_s
        while not done and not stop.is_set() and time.monotonic() < give_up:
            if attempts:
                republish()
                stats.tick_retries += 1
            clock.send(tick)
            attempts += 1
            done = answered(stats.ticks, retry_s)
        if not done:
            stats.command_timeouts += 1
        each_tick()
        stats.ticks += 1
    return stats


MAX_ITEMS_PER_TICK = 100_000  # more MWD items in one period is a corrupt tick


@dataclass
class FollowerStats:
    ticks: int = 0
    sync_timeouts: int = 0
    invalid_ticks: int = 0
    malformed: int = 0


def follow(
    clock: Channel[bytes],
    wait_for: Callable[[ClockTick, float], bool],
    step: Callable[[ClockTick], None],
    resend: Callable[[int], None],
    sync_timeout_s: float,
    stop: threading.Event,
    each_poll: Callable[[], None] = lambda: None,
    period_ns: int | None = None,
) -> FollowerStats:
    """The controller's half: ``wait_for(tick, timeout) -> bool`` until the announced items
    have arrived; ``step(tick)`` computes and publishes; ``resend(seq)`` repeats a command."""
    stats = FollowerStats()
    invalid_report = DecadeReport()
    last_seq, last_t, last_items = -1, -1, 0
    while not stop.is_set():
        payload = clock.recv(0.2)
        each_poll()
        if payload is None:
            continue
        try:
            tick = ClockTick.decode(payload)
        except WireError:
            stats.malformed += 1
            continue
        if tick.seq == last_seq and tick.t_ns == last_t:
            resend(tick.seq)
            continue
        on_time = period_ns is None or tick.t_ns == (tick.seq + 1) * period_ns
        items_ok = last_items <= tick.mwd_frames_sent <= last_items + MAX_ITEMS_PER_TICK
        if tick.seq != last_seq + 1 or tick.t_ns <= last_t or not on_time or not items_ok:
            stats.invalid_ticks += 1
            if invalid_report.due(stats.invalid_ticks):
                log.warning(
                    "%d invalid clock ticks refused (forged or corrupt)", stats.invalid_ticks
                )
            continue
        if not wait_for(tick, sync_timeout_s):
            stats.sync_timeouts += 1
        step(tick)
        stats.ticks += 1
        last_seq, last_t, last_items = tick.seq, tick.t_ns, tick.mwd_frames_sent
    return stats
