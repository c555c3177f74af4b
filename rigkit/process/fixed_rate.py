"""The absolute-deadline loop both services run in realtime.

Deadlines are ``start + k period`` on the clock (python-can's ``broadcastmanager`` idea):
a late wake never shifts later deadlines; a tick that ends past the next deadline is an
overrun, and the deadlines it missed are skipped (counted, not replayed in a burst).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from rigkit.process.clock import Clock
from rigkit.process.stats import LOOP_HISTOGRAM, DurationHistogram


class LoopTiming:
    """Lateness (wake - deadline), compute time per tick and overruns."""

    def __init__(self) -> None:
        self.lateness = DurationHistogram(*LOOP_HISTOGRAM)
        self.compute = DurationHistogram(*LOOP_HISTOGRAM)
        self.overruns = 0
        self.ticks = 0

    def summary(self) -> dict[str, Any]:
        return {
            "ticks": self.ticks,
            "overruns": self.overruns,
            "overrun_fraction": self.overruns / self.ticks if self.ticks else 0.0,
            "lateness_ms": self.lateness.summary(),
            "compute_ms": self.compute.summary(),
        }


def run_fixed_rate(
    clock: Clock,
    period_ns: int,
    first_deadline_ns: int,
    tick: Callable[[int, float], bool],
    stop: threading.Event,
    timing: LoopTiming,
) -> None:
    """Call ``tick(wake_ns, lateness_s)`` at every deadline until it returns False or
    ``stop`` is set."""
    deadline = first_deadline_ns
    while not stop.is_set():
        clock.sleep_until(deadline)
        wake = clock.now_ns()
        lateness = (wake - deadline) * 1e-9
        more = tick(wake, lateness)
        done = clock.now_ns()
        timing.ticks += 1
        timing.lateness.add(lateness)
        timing.compute.add((done - wake) * 1e-9)
        deadline += period_ns
        if done > deadline:
            timing.overruns += 1
            deadline += ((done - deadline) // period_ns + 1) * period_ns
        if not more:
            return
