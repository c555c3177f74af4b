"""``stickslip-controller``: the fixed-rate controller service.

realtime: one loop on absolute deadlines of CLOCK_MONOTONIC at ``loop.rate_hz``; per tick
it drains the measurement channels, evaluates the law with delay compensation, applies
safety, publishes the top-drive command and records lateness, overruns and compute time.
lockstep: the same per-tick work, paced by the plant's ClockTick messages (virtual time).

Start-up prints ``READY`` on stdout and sends READY=1 once the loop runs; WATCHDOG=1 is
sent from inside the loop; SIGTERM or SIGINT ends the loop, sends STOPPING=1, flushes the
trace and writes the stats file.  Exit status: 0 on a clean stop, 2 on bad config.
"""

from __future__ import annotations

import json
import logging
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from controller.config import ControllerConfig
from controller.process.clock import MonotonicClock
from controller.process.entry import service_main
from controller.process.notify import Notifier, apply_scheduling, settle_memory
from controller.process.stats import DurationHistogram
from controller.runtime import ControllerRuntime
from controller.telemetry import open_trace
from controller.transport.channel import (
    CanSettings,
    ZenohSession,
    open_can_channel,
)
from controller.wire import KEY_CLOCK, KEY_COMMAND, KEY_MWD, KEY_SURFACE, ClockTick, WireError

log = logging.getLogger("stickslip.controller")


class LoopTiming:
    """Lateness (wake - deadline), compute time per tick and overruns."""

    def __init__(self) -> None:
        self.lateness = DurationHistogram(resolution_s=1e-6, limit_s=1.0)
        self.compute = DurationHistogram(resolution_s=1e-6, limit_s=1.0)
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


def run(config: ControllerConfig, stop: threading.Event) -> dict[str, Any]:
    # before any thread exists: Zenoh's and Rerun's threads inherit the core and policy,
    # so none of them can hold the GIL from a busier core while the loop waits for it
    apply_scheduling(config.loop.cpu_affinity, config.loop.realtime_priority)
    epoch_ns = config.trace.epoch_ns if config.trace.epoch_ns >= 0 else time.monotonic_ns()
    notifier = Notifier()
    zenoh = ZenohSession(
        listen=config.zenoh.listen,
        connect=config.zenoh.connect,
        mode=config.zenoh.mode,
        allow_remote=config.zenoh.allow_remote,
    )
    trace = open_trace(config.trace, zenoh)
    channels: list[Any] = []
    timing = LoopTiming()
    runtime: ControllerRuntime | None = None
    sync_timeouts = 0
    try:
        command = zenoh.channel(KEY_COMMAND, publish=True, subscribe=False)
        surface = zenoh.channel(KEY_SURFACE, publish=False, subscribe=True)
        channels += [command, surface]
        if config.mwd.transport == "can":
            mwd = open_can_channel(CanSettings(config.mwd.can_interface, config.mwd.can_channel))
        else:
            mwd = zenoh.channel(KEY_MWD, publish=False, subscribe=True)
        channels.append(mwd)
        runtime = ControllerRuntime(
            config,
            mwd,
            surface,
            command,
            trace,
            epoch_ns=0 if config.loop.mode == "lockstep" else epoch_ns,
        )
        if config.loop.mode == "lockstep":
            clock_channel = zenoh.channel(KEY_CLOCK, publish=False, subscribe=True)
            channels.append(clock_channel)
            announce_ready(notifier, config)
            sync_timeouts = _lockstep_loop(config, runtime, clock_channel, notifier, timing, stop)
        else:
            announce_ready(notifier, config)
            _realtime_loop(config, runtime, notifier, timing, stop, epoch_ns)
    finally:
        notifier.stopping()
        for channel in channels:
            channel.close()
        trace.close()
        zenoh.close()
        notifier.close()
    stats = {
        "timing": timing.summary(),
        "sync_timeouts": sync_timeouts,
        **(runtime.stats() if runtime else {}),
        "trace": trace.stats(),
    }
    if config.trace.stats_path:
        Path(config.trace.stats_path).write_text(json.dumps(stats, indent=2) + "\n")
    return stats


def announce_ready(notifier: Notifier, config: ControllerConfig) -> None:
    settle_memory()
    notifier.ready(f"{config.loop.mode} at {config.loop.rate_hz:g} Hz")
    print("READY", flush=True)


def _realtime_loop(
    config: ControllerConfig,
    runtime: ControllerRuntime,
    notifier: Notifier,
    timing: LoopTiming,
    stop: threading.Event,
    epoch_ns: int,
) -> None:
    clock = MonotonicClock()
    period_ns = round(1e9 / config.loop.rate_hz)
    end_ns = epoch_ns + int(config.loop.duration_s * 1e9) if config.loop.duration_s > 0 else None
    deadline = clock.now_ns() + period_ns
    stall_at = (
        deadline + int(config.loop.fault_stall_after_s * 1e9)
        if config.loop.fault_stall_after_s > 0
        else None
    )
    seq = 0
    while not stop.is_set():
        clock.sleep_until(deadline)
        wake = clock.now_ns()
        if stall_at is not None and wake >= stall_at:
            log.warning("fault injection: the control loop hangs now")
            stop.wait()  # no more ticks, no more watchdog pings
            break
        lateness = (wake - deadline) * 1e-9
        runtime.poll_inputs(wake)
        runtime.step(wake, seq, lateness)
        done = clock.now_ns()
        timing.ticks += 1
        timing.lateness.add(lateness)
        timing.compute.add((done - wake) * 1e-9)
        seq += 1
        notifier.watchdog_if_due()
        deadline += period_ns
        if done > deadline:
            timing.overruns += 1
            missed = (done - deadline) // period_ns + 1
            deadline += missed * period_ns
        if end_ns is not None and wake >= end_ns:
            break


def _lockstep_loop(
    config: ControllerConfig,
    runtime: ControllerRuntime,
    clock_channel: Any,
    notifier: Notifier,
    timing: LoopTiming,
    stop: threading.Event,
) -> int:
    last_seq = -1
    sync_timeouts = 0
    while not stop.is_set():
        payload = clock_channel.recv(0.2)
        notifier.watchdog_if_due()
        if payload is None:
            continue
        try:
            tick = ClockTick.decode(payload)
        except WireError:
            runtime.malformed += 1
            continue
        if tick.seq <= last_seq:
            runtime.resend_last(tick.seq)
            continue
        started = time.perf_counter()
        runtime.poll_inputs(tick.t_ns)
        if not runtime.wait_for_frames(tick.mwd_frames_sent, tick.t_ns, config.loop.sync_timeout_s):
            sync_timeouts += 1
        runtime.step(tick.t_ns, tick.seq)
        timing.ticks += 1
        timing.compute.add(time.perf_counter() - started)
        last_seq = tick.seq
    return sync_timeouts


def main(argv: Sequence[str] | None = None) -> int:
    return service_main("stickslip-controller", __doc__, ControllerConfig, run, argv)


if __name__ == "__main__":
    sys.exit(main())
