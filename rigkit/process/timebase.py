"""One time base per run: where t = 0 is, on which clock, and where the traces start.

t = 0 is the instant the bit engages.  Messages carry absolute times on the run's clock
(``origin_ns + t``): CLOCK_MONOTONIC in realtime, the plant's virtual time (origin 0) in
lockstep.  Traces are written on the ``sim_time`` timeline relative to ``trace_epoch_ns``,
which the harness gives every process of a run, so that their files line up.
"""

from __future__ import annotations

import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Timebase:
    origin_ns: int = 0
    trace_epoch_ns: int = 0

    @classmethod
    def for_run(cls, lockstep: bool, trace_epoch_ns: int) -> Timebase:
        """Lockstep: virtual time from 0.  Realtime: now on CLOCK_MONOTONIC; the trace epoch
        defaults (``trace_epoch_ns < 0``) to the origin."""
        origin = 0 if lockstep else time.monotonic_ns()
        return cls(origin, trace_epoch_ns if trace_epoch_ns >= 0 and not lockstep else origin)

    def absolute(self, t_ns: int) -> int:
        """A run time (from t = 0) as a message time."""
        return self.origin_ns + t_ns

    def trace(self, absolute_ns: int) -> int:
        """A message time as a trace time."""
        return absolute_ns - self.trace_epoch_ns
