"""``stickslip-plant``: the plant-emulator service (drillstring, top drive, MWD tool).

realtime: the model is stepped on CLOCK_MONOTONIC (1 ms steps, caught up in batches if
the process falls behind), commands are applied as they arrive, MWD samples leave at
their delivery times, surface signals at ``surface_rate_hz``.
lockstep: per control period the plant advances one period, sends what the MWD tool
has delivered by then, publishes a ClockTick with the count of frames on the wire and
waits for the controller's command for that tick (re-sending the tick if it goes
unanswered, holding the last command after ``command_timeout_s``).

READY on stdout / READY=1 once running; SIGTERM stops it (lockstep stops by itself after
``scenario.duration_s`` and prints DONE).  On exit the trace is flushed and the true
signals are written to ``trace.trace_path`` (.npz) for the harness's metrics.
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

import numpy as np

from controller.process.entry import CONFIG_ERRORS, service_main
from controller.process.notify import Notifier, apply_scheduling, settle_memory
from controller.telemetry import open_trace
from controller.transport.channel import (
    CanSettings,
    CountingChannel,
    FaultInjector,
    ZenohSession,
    open_can_channel,
)
from controller.well import WellError, load_well
from controller.wire import KEY_CLOCK, KEY_COMMAND, KEY_MWD, KEY_SURFACE, ClockTick
from plant_emulator.config import PlantConfig
from plant_emulator.emulator import TRACE_PATHS, PlantEmulator

log = logging.getLogger("stickslip.plant")

BLUEPRINT = (
    (
        "Bit speed and top drive [rad/s]",
        ("plant/bit_speed", "plant/top_drive_speed", "controller/command", "controller/z_delayed"),
    ),
    ("Torque on bit [N m]", ("plant/torque_on_bit", "plant/surface_torque")),
    ("Axial y [m]", ("plant/axial_y",)),
    ("Timing [ms]", ("controller/latency_ms", "controller/lateness_ms", "controller/compute_ms")),
)


def run(config: PlantConfig, stop: threading.Event) -> dict[str, Any]:
    well = load_well(config.scenario.well or None)
    lockstep = config.loop.mode == "lockstep"
    origin_ns = 0 if lockstep else time.monotonic_ns()  # t = 0: the bit engages now
    timeline_ns = config.trace.epoch_ns if config.trace.epoch_ns >= 0 else origin_ns
    notifier = Notifier()
    apply_scheduling(config.loop.cpu_affinity, 0)
    zenoh = ZenohSession(listen=config.zenoh.listen, connect=config.zenoh.connect)
    trace = open_trace(config.trace, zenoh)
    trace.blueprint(BLUEPRINT)
    channels: list[Any] = []
    emulator: PlantEmulator | None = None
    mwd: Any = None
    extra: dict[str, Any] = {}
    try:
        surface = zenoh.channel(KEY_SURFACE, publish=True, subscribe=False)
        commands = zenoh.channel(KEY_COMMAND, publish=False, subscribe=True)
        channels += [surface, commands]
        if config.mwd.transport == "can":
            base = open_can_channel(CanSettings(config.can.interface, config.can.channel))
        else:
            base = zenoh.channel(KEY_MWD, publish=True, subscribe=False)
        wire: CountingChannel[Any] = CountingChannel(base)
        mwd = FaultInjector(wire, config.faults) if config.faults.any() else wire
        channels.append(mwd)
        emulator = PlantEmulator(
            config,
            well,
            mwd,
            surface,
            commands,
            trace,
            epoch_ns=origin_ns,
            trace_offset_ns=0 if lockstep else origin_ns - timeline_ns,
            keep_records=bool(config.trace.trace_path),
        )
        if lockstep:
            clock = zenoh.channel(KEY_CLOCK, publish=True, subscribe=False)
            channels.append(clock)
            settle_memory()
            notifier.ready("lockstep")
            print("READY", flush=True)
            extra = _lockstep(config, emulator, clock, wire, notifier, stop)
            print("DONE", flush=True)
        else:
            settle_memory()
            notifier.ready("realtime")
            print("READY", flush=True)
            extra = _realtime(config, emulator, notifier, stop, origin_ns)
    finally:
        notifier.stopping()
        if emulator is not None and config.trace.trace_path:
            np.savez(config.trace.trace_path, **emulator.records())  # type: ignore[arg-type]
        for channel in channels:
            channel.close()
        trace.close()
        zenoh.close()
        notifier.close()
    stats = {**(emulator.stats() if emulator else {}), **extra, "trace": trace.stats()}
    if isinstance(mwd, FaultInjector):
        stats["link_faults"] = mwd.counts
    if config.trace.stats_path:
        Path(config.trace.stats_path).write_text(json.dumps(stats, indent=2) + "\n")
    return stats


def _lockstep(
    config: PlantConfig,
    emulator: PlantEmulator,
    clock: Any,
    wire: CountingChannel,
    notifier: Notifier,
    stop: threading.Event,
) -> dict[str, Any]:
    period_ns = round(1e9 / config.loop.control_rate_hz)
    end_ns = int(config.scenario.duration_s * 1e9)
    t_ns, seq, timeouts, retries = 0, 0, 0, 0
    while t_ns < end_ns and not stop.is_set():
        t_ns += period_ns
        emulator.advance_to(t_ns)
        emulator.publish_surface()
        tick = ClockTick(t_ns, seq, wire.sent).encode()
        answered = False
        give_up = time.monotonic() + config.loop.command_timeout_s
        while not answered and not stop.is_set() and time.monotonic() < give_up:
            clock.send(tick)
            answered = emulator.poll_commands(seq, timeout=config.loop.tick_retry_s)
            retries += 0 if answered else 1
        if not answered:
            timeouts += 1
        notifier.watchdog_if_due()
        seq += 1
    return {"ticks": seq, "command_timeouts": timeouts, "tick_retries": retries}


def _realtime(
    config: PlantConfig,
    emulator: PlantEmulator,
    notifier: Notifier,
    stop: threading.Event,
    epoch_ns: int,
) -> dict[str, Any]:
    from controller.process.clock import MonotonicClock

    clock = MonotonicClock()
    step_ns = round(emulator.step_s * 1e9)
    surface_every = max(1, round(1.0 / (config.loop.surface_rate_hz * emulator.step_s)))
    end_ns = int(config.scenario.duration_s * 1e9) if config.scenario.duration_s > 0 else None
    deadline, wakes, behind = epoch_ns + step_ns, 0, 0
    last_surface = -1
    while not stop.is_set():
        clock.sleep_until(deadline)
        now_rel = clock.now_ns() - epoch_ns
        emulator.poll_commands()
        emulator.advance_to(now_rel)
        index = emulator.stepper.step_index // surface_every
        if index != last_surface:
            emulator.publish_surface()
            last_surface = index
        wakes += 1
        notifier.watchdog_if_due()
        deadline += step_ns
        lag = clock.now_ns() - deadline
        if lag > 0:
            behind += 1
            deadline += (lag // step_ns + 1) * step_ns
        if end_ns is not None and now_rel >= end_ns:
            break
    return {"wakes": wakes, "behind": behind}


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        "stickslip-plant", __doc__, PlantConfig, run, argv, (*CONFIG_ERRORS, WellError)
    )


__all__ = ["TRACE_PATHS", "main", "run"]

if __name__ == "__main__":
    sys.exit(main())
