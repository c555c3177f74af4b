"""``stickslip-controller``: the fixed-rate controller service.

realtime: one loop on absolute deadlines of CLOCK_MONOTONIC at ``loop.rate_hz``
(:mod:`rigkit.process.fixed_rate`); per tick it drains the measurement channels,
evaluates the law with delay compensation, applies safety, publishes the top-drive
command and records lateness, overruns and compute time.
lockstep: the same per-tick work, paced by the plant's ClockTick messages
(:mod:`rigkit.process.lockstep`).

Start-up prints ``READY`` on stdout and sends READY=1 once the loop runs; WATCHDOG=1 is
sent from inside the loop; SIGTERM or SIGINT ends the loop, sends STOPPING=1, flushes the
trace and writes the stats file.  Exit status: 0 on a clean stop, 2 on bad config.
"""

from __future__ import annotations

import logging
import sys
import threading
from collections.abc import Sequence
from typing import Any

from controller.config import ControllerConfig
from controller.hmi.board import StatusBoard
from controller.hmi.thread import HmiError, HmiThread
from controller.hmi.zenoh_operator import ZenohOperator
from controller.runtime import ControllerRuntime
from rigkit.command_auth import ActionGate, WriterKeys, hmi_keys, key_from_setting
from rigkit.process.clock import MonotonicClock
from rigkit.process.entry import CONFIG_ERRORS, service_main
from rigkit.process.fixed_rate import LoopTiming, run_fixed_rate
from rigkit.process.lockstep import FollowerStats, follow
from rigkit.process.resources import ServiceResources, write_stats
from rigkit.process.timebase import Timebase
from rigkit.transport.links import mwd_link
from rigkit.wire import (
    KEY_CLOCK,
    KEY_COMMAND,
    KEY_DRAWWORKS,
    KEY_LEASE,
    KEY_OPERATOR,
    KEY_STATUS,
    KEY_SURFACE,
    KEY_WOB_COMMAND,
    ClockTick,
)

log = logging.getLogger("stickslip.controller")


def run(config: ControllerConfig, stop: threading.Event) -> dict[str, Any]:
    lockstep = config.loop.mode == "lockstep"
    timebase = Timebase.for_run(lockstep, config.trace.epoch_ns)
    timing = LoopTiming()
    follower = FollowerStats()
    runtime: ControllerRuntime | None = None
    loop = config.loop
    command_key = key_from_setting(config.command.key_file, "command.key_file")
    operator_keys = hmi_keys(config.hmi.zenoh_keys)
    with ServiceResources(
        config.zenoh, config.trace, loop.cpu_affinity, loop.realtime_priority
    ) as res:
        res.trace.blueprint()
        command = res.channel(KEY_COMMAND, publish=True, subscribe=False)
        surface = res.channel(KEY_SURFACE, publish=False, subscribe=True)
        lease = res.channel(KEY_LEASE, publish=False, subscribe=True)
        wob_on = config.wob.mode != "off"
        wob_command = (
            res.channel(KEY_WOB_COMMAND, publish=True, subscribe=False) if wob_on else None
        )
        drawworks = res.channel(KEY_DRAWWORKS, publish=False, subscribe=True) if wob_on else None
        link = mwd_link(config.mwd.transport)
        ends = config.link_ends(res.zenoh)
        mwd = res.track(link.open(ends, False))
        probes = link.open_downlink(ends, mwd, False)
        if probes is not mwd:
            res.track(probes)
        runtime = ControllerRuntime(
            config,
            mwd,
            surface,
            command,
            res.trace,
            timebase,
            downlink=probes,
            lease=lease,
            command_key=command_key,
            wob_command=wob_command,
            drawworks=drawworks,
        )
        hmi = _operator_interfaces(config, runtime, res, operator_keys)
        if hmi is not None:
            res.track(hmi)  # stopped with the channels
        if lockstep:
            clock = res.channel(KEY_CLOCK, publish=False, subscribe=True)
            res.ready(f"{loop.mode} at {loop.rate_hz:g} Hz")
            follower = _lockstep(config, runtime, clock, res, timing, stop)
        else:
            res.ready(f"{loop.mode} at {loop.rate_hz:g} Hz")
            _realtime(config, runtime, res, timing, stop, timebase)
    summary = timing.summary()
    if runtime is not None:  # the control computation, as traced per tick
        summary["compute_ms"] = runtime.compute.summary()
    stats = {
        "timing": summary,
        "sync_timeouts": follower.sync_timeouts,
        "invalid_ticks": follower.invalid_ticks,
        **(runtime.stats() if runtime else {}),
        "trace": res.trace.stats(),
    }
    if runtime is not None:
        stats["malformed"] = runtime.malformed + follower.malformed
    write_stats(config.trace.stats_path, stats)
    return stats


def _operator_interfaces(
    config: ControllerConfig,
    runtime: ControllerRuntime,
    res: ServiceResources,
    hmi_keys_of: WriterKeys,
) -> HmiThread | None:
    """The status board, the operator keys on Zenoh, and the HMI servers ``[hmi]`` asks for."""
    board = StatusBoard(runtime.inbox, config.operator, config.law.mode)
    runtime.status_listeners.append(board.post)
    zenoh_operator = ZenohOperator(
        res.channel(KEY_OPERATOR, publish=False, subscribe=True),
        res.channel(KEY_STATUS, publish=True, subscribe=False),
        board,
        ActionGate(hmi_keys_of),
    )
    runtime.status_listeners.append(zenoh_operator.publish)
    runtime.operator_inputs.append(zenoh_operator.poll)
    if not (config.hmi.opcua or config.hmi.web):
        return None
    hmi = HmiThread(config.hmi, board, config.status.rate_hz).start()
    served = [f"OPC UA {config.hmi.opcua_endpoint}"] if config.hmi.opcua else []
    if config.hmi.web:
        served.append(f"web http://{config.hmi.web_host}:{config.hmi.web_port}/")
    log.info("HMI: %s", ", ".join(served))
    return hmi


def _realtime(
    config: ControllerConfig,
    runtime: ControllerRuntime,
    res: ServiceResources,
    timing: LoopTiming,
    stop: threading.Event,
    timebase: Timebase,
) -> None:
    clock = MonotonicClock()
    period_ns = round(1e9 / config.loop.rate_hz)
    duration = config.loop.duration_s
    end_ns = timebase.absolute(int(duration * 1e9)) if duration > 0 else None
    first = clock.now_ns() + period_ns
    stall = config.loop.fault_stall_after_s
    stall_at = first + int(stall * 1e9) if stall > 0 else None
    seq = 0

    def tick(wake: int, lateness: float) -> bool:
        nonlocal seq
        if stall_at is not None and wake >= stall_at:
            log.warning("fault injection: the control loop hangs now")
            stop.wait()  # no more ticks, no more watchdog pings
            return False
        runtime.poll_inputs(wake)
        runtime.step(wake, seq, lateness)
        seq += 1
        res.notifier.watchdog_if_due()
        return end_ns is None or wake < end_ns

    run_fixed_rate(clock, period_ns, first, tick, stop, timing)


def _lockstep(
    config: ControllerConfig,
    runtime: ControllerRuntime,
    clock: Any,
    res: ServiceResources,
    timing: LoopTiming,
    stop: threading.Event,
) -> FollowerStats:
    def step(tick: ClockTick) -> None:
        runtime.step(tick.t_ns, tick.seq)  # it times the control computation itself
        timing.ticks += 1

    def wait_for(tick: ClockTick, timeout: float) -> bool:
        return runtime.wait_for(tick.mwd_frames_sent, tick.t_ns, timeout)

    return follow(
        clock,
        wait_for,
        step,
        runtime.resend_last,
        config.loop.sync_timeout_s,
        stop,
        res.notifier.watchdog_if_due,
        period_ns=round(1e9 / config.loop.rate_hz),
    )


def main(argv: Sequence[str] | None = None) -> int:
    errors = (*CONFIG_ERRORS, HmiError)
    return service_main("stickslip-controller", __doc__, ControllerConfig, run, argv, errors)


if __name__ == "__main__":
    sys.exit(main())
