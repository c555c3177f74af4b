"""Clocks: monotonic in production, virtual in tests and lockstep runs.

A fixed-rate loop asks ``now_ns()`` and ``sleep_until(t_ns)``; with :class:`VirtualClock`
the sleep just moves time, so closed loops in tests never call ``time.sleep``.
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


class VirtualClock:
    """Time that moves only when told to."""

    def __init__(self, start_ns: int = 0):
        self._now = start_ns

    def now_ns(self) -> int:
        return self._now

    def sleep_until(self, t_ns: int) -> None:
        self._now = max(self._now, t_ns)

    def set(self, t_ns: int) -> None:
        if t_ns < self._now:
            raise ValueError(f"virtual time cannot go back ({t_ns} < {self._now})")
        self._now = t_ns
