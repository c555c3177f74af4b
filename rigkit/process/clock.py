"""The clock of the realtime loop: CLOCK_MONOTONIC with absolute-deadline sleeps.

Lockstep runs and the in-process harness need no clock object: their time is the plant's
virtual time, carried by the ClockTick messages (or passed directly), so closed loops in
tests never call ``time.sleep``.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_ns(self) -> int: ...

    def sleep_until(self, t_ns: int) -> None: ...


class MonotonicClock:
    """CLOCK_MONOTONIC: shared by every process on the host, never steps backwards."""

    SPIN_NS = 100_000  # the last 0.1 ms is spent polling: sleep() overshoots by about that

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def sleep_until(self, t_ns: int) -> None:
        while True:
            remaining = t_ns - time.monotonic_ns()
            if remaining <= 0:
                return
            if remaining > self.SPIN_NS:
                time.sleep((remaining - self.SPIN_NS) / 1e9)
