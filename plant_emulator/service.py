"""``stickslip-plant``: the plant-emulator service (drillstring, top drive, MWD tool).

realtime: the model is stepped on CLOCK_MONOTONIC (1 ms steps on the shared fixed-rate
loop, caught up in batches if the process falls behind), commands are applied as they
arrive, MWD samples leave at their delivery times, surface signals at
``surface_rate_hz``.
lockstep: the leading half of the handshake of :mod:`rigkit.process.lockstep`: per
control period the plant advances one period, sends what the MWD tool has delivered by
then and a surface sample, publishes a ClockTick and waits for the controller's command.

READY on stdout / READY=1 once running; SIGTERM stops it; after ``scenario.duration_s``
(when it is not 0) it stops by itself and prints DONE.  On exit the trace is flushed and the true
signals are written to ``trace.trace_path`` (.npz) for the harness's metrics.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from plant_emulator.config import PlantConfig
from plant_emulator.emulator import TRACE_PATHS, PlantEmulator
from plant_emulator.stepper import load_kernels
from rigkit.command_auth import gateway_keys
from rigkit.process.clock import MonotonicClock
from rigkit.process.entry import CONFIG_ERRORS, service_main
from rigkit.process.fixed_rate import LoopTiming, run_fixed_rate
from rigkit.process.lockstep import lead
from rigkit.process.resources import ServiceResources, write_stats
from rigkit.process.timebase import Timebase
from rigkit.transport.channel import Channel, CountingChannel
from rigkit.transport.faults import FaultInjector
from rigkit.transport.links import mwd_link
from rigkit.well import WellError, load_well
from rigkit.wire import (
    KEY_CLOCK,
    KEY_COMMAND,
    KEY_DRAWWORKS,
    KEY_LEASE,
    KEY_SURFACE,
    KEY_WOB_COMMAND,
)


def run(config: PlantConfig, stop: threading.Event) -> dict[str, Any]:
    well = load_well(config.scenario.well or None)
    keys = gateway_keys(config.gateway.key_files())
    lockstep = config.loop.mode == "lockstep"
    emulator: PlantEmulator | None = None
    mwd: Channel[Any] | None = None
    extra: dict[str, Any] = {}
    with ServiceResources(config.zenoh, config.trace, config.loop.cpu_affinity) as res:
        res.trace.blueprint()
        surface = res.channel(KEY_SURFACE, publish=True, subscribe=False)
        commands = res.channel(KEY_COMMAND, publish=False, subscribe=True)
        lease = res.channel(KEY_LEASE, publish=True, subscribe=False)
        wob_commands = res.channel(KEY_WOB_COMMAND, publish=False, subscribe=True)
        drawworks = res.channel(KEY_DRAWWORKS, publish=True, subscribe=False)
        link = mwd_link(config.mwd.transport)
        ends = config.link_ends(res.zenoh)
        uplink = link.open(ends, True)
        wire: CountingChannel[Any] = CountingChannel(uplink)
        mwd = res.track(FaultInjector(wire, config.faults) if config.faults.any() else wire)
        probes = link.open_downlink(ends, uplink, True)
        if probes is not uplink:
            res.track(probes)
        # t = 0 once the set-up is done: a realtime loop starting late would first catch
        # up on the set-up's time, the model running ahead of the wall clock
        load_kernels(well, config.scenario.omega0, config.loop.max_step_s)
        timebase = Timebase.for_run(lockstep, config.trace.epoch_ns)
        emulator = PlantEmulator(
            config,
            well,
            mwd,
            surface,
            commands,
            res.trace,
            timebase,
            keep_records=bool(config.trace.trace_path),
            downlink=probes,
            lease=lease,
            keys=keys,
            wob_commands=wob_commands,
            drawworks_status=drawworks,
        )
        try:
            if lockstep:
                clock = res.channel(KEY_CLOCK, publish=True, subscribe=False)
                res.ready("lockstep")
                extra = _lockstep(config, emulator, clock, wire, res, stop)
                print("DONE", flush=True)
            else:
                res.ready("realtime")
                extra = _realtime(config, emulator, res, stop, timebase)
                if not stop.is_set():
                    print("DONE", flush=True)  # the scenario's length, not a stop request
        finally:
            if config.trace.trace_path:
                np.savez(config.trace.trace_path, **emulator.records())  # type: ignore[arg-type]
            if config.mwd.keeps_log and config.trace.mwd_log_path:
                write_memory_log(config.trace.mwd_log_path, emulator.mwd.log)
    stats = {**emulator.stats(), **extra, "trace": res.trace.stats()}
    if isinstance(mwd, FaultInjector):
        stats["link_faults"] = mwd.counts
    write_stats(config.trace.stats_path, stats)
    return stats


def write_memory_log(path: str, log: list[tuple[int, float]]) -> None:
    """The memory-mode tool's log as it is read out after the run: tool time, bit speed."""
    table = np.array(log, dtype=float).reshape(-1, 2)
    table[:, 0] *= 1e-9
    np.savetxt(path, table, delimiter=",", header="tool_time_s,bit_speed", comments="")


def _lockstep(
    config: PlantConfig,
    emulator: PlantEmulator,
    clock: Channel[bytes],
    wire: CountingChannel[Any],
    res: ServiceResources,
    stop: threading.Event,
) -> dict[str, Any]:
    def advance(t_ns: int) -> int:
        emulator.advance_to(t_ns)
        emulator.publish_surface()
        emulator.publish_drawworks()
        emulator.publish_lease()
        return wire.sent

    def answered(seq: int, timeout: float) -> bool:
        if not emulator.poll_commands(seq, timeout=timeout):
            return False
        emulator.poll_wob_commands()
        emulator.take_announced_probes(config.loop.command_timeout_s)
        return True

    stats = lead(
        round(1e9 / config.loop.control_rate_hz),
        int(config.scenario.duration_s * 1e9),
        advance,
        emulator.publish_surface,
        clock,
        answered,
        config.loop.tick_retry_s,
        config.loop.command_timeout_s,
        stop,
        res.notifier.watchdog_if_due,
    )
    return stats.as_dict()


def _realtime(
    config: PlantConfig,
    emulator: PlantEmulator,
    res: ServiceResources,
    stop: threading.Event,
    timebase: Timebase,
) -> dict[str, Any]:
    step_ns = round(emulator.step_s * 1e9)
    surface_every = max(1, round(1.0 / (config.loop.surface_rate_hz * emulator.step_s)))
    duration = config.scenario.duration_s
    end_ns = int(duration * 1e9) if duration > 0 else None
    timing = LoopTiming()
    last_surface = -1

    def tick(wake: int, lateness: float) -> bool:
        nonlocal last_surface
        now_rel = wake - timebase.origin_ns
        emulator.poll_commands()
        emulator.poll_wob_commands()
        emulator.advance_to(now_rel)
        emulator.publish_lease()
        index = emulator.stepper.step_index // surface_every
        if index != last_surface:
            emulator.publish_surface()
            emulator.publish_drawworks()
            last_surface = index
        res.notifier.watchdog_if_due()
        return end_ns is None or now_rel < end_ns

    run_fixed_rate(MonotonicClock(), step_ns, timebase.origin_ns + step_ns, tick, stop, timing)
    return {"wakes": timing.ticks, "behind": timing.overruns}


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        "stickslip-plant", __doc__, PlantConfig, run, argv, (*CONFIG_ERRORS, WellError)
    )


__all__ = ["TRACE_PATHS", "main", "run"]

if __name__ == "__main__":
    sys.exit(main())
