"""Both services composed in one process, in virtual time, over in-memory channels.

The same :class:`ControllerRuntime` and :class:`PlantEmulator` the services run, the same
wire encoding (CAN frames through the DBC, or Zenoh payloads), lockstep semantics: per
control period the plant advances, delivers what the MWD tool has sent, and the
controller answers.  Deterministic and fast: for tests and sweeps of the product loop.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.config import ControllerConfig
from controller.runtime import ControllerRuntime
from hil.evaluation.metrics import drawworks_summary, request_in_force, run_metrics, sensing_summary
from hil.evaluation.segments import segments
from hil.scenarios.scenario import Scenario
from plant_emulator.config import PlantConfig
from plant_emulator.emulator import PlantEmulator
from rigkit.command_auth import KEY_BYTES, WriterKeys
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import CountingChannel, InMemoryChannel
from rigkit.transport.faults import FaultInjector
from rigkit.well import Well


@dataclass
class VirtualRun:
    records: dict[str, np.ndarray]
    summary: dict[str, Any]
    controller: ControllerRuntime
    plant: PlantEmulator
    events: list[tuple[float, str]]  # (t [s], text): what the controller said, in order
    # per tick: t [s], command, z_delayed, zdot_delayed, source, z's t [s], the request
    ticks: np.ndarray
    statuses: list[dict[str, Any]]  # the driller's status, every status period


def run_virtual(
    scenario: Scenario,
    transport: str | None = None,
    overrides: dict[str, Any] | None = None,
    tamper: Any = None,
    operator: Any = None,
) -> VirtualRun:
    """Run ``scenario`` (over ``transport``, default its own ``[mwd] transport``, with
    ``overrides`` laid over its tables); ``tamper(t_ns, mwd_channel)`` may inject raw items
    each tick, and ``operator(t_ns, inbox)`` submit live actions (as the HMIs do) before
    each step.  The summary has the shape ``hil run`` writes."""
    changes = dict(overrides or {})
    if transport is not None and transport != scenario.transport:
        changes["mwd"] = {**changes.get("mwd", {}), "transport": transport}
    if changes:
        scenario = scenario.with_tables(changes)
    run = run_in_process(
        scenario.plant,
        scenario.controller,
        scenario.well,
        tamper,
        law_well=scenario.law_well,
        operator=operator,
    )
    run.summary.update(scenario.described_wells())
    run.summary.update(scenario=scenario.name, transport=scenario.transport)
    return run


def run_in_process(
    plant_cfg: PlantConfig,
    ctl_cfg: ControllerConfig,
    well: Well,
    tamper: Any = None,
    law_well: Well | None = None,
    operator: Any = None,
) -> VirtualRun:
    """The plant and the controller runtime over in-memory channels, lockstep at the
    controller's rate (the ClockTick handshake reduced to direct calls, in its order).
    The law is tuned on ``law_well`` (default: the plant's ``well``)."""
    mwd_wire: InMemoryChannel[Any] = InMemoryChannel()
    surface: InMemoryChannel[bytes] = InMemoryChannel()
    commands: InMemoryChannel[bytes] = InMemoryChannel()
    downlink: InMemoryChannel[Any] = InMemoryChannel()
    lease: InMemoryChannel[bytes] = InMemoryChannel()
    wob_commands: InMemoryChannel[bytes] = InMemoryChannel()
    drawworks: InMemoryChannel[bytes] = InMemoryChannel()
    counting: CountingChannel[Any] = CountingChannel(mwd_wire)
    mwd_out: Any = FaultInjector(counting, plant_cfg.faults) if plant_cfg.faults.any() else counting
    off = TraceSink("", "virtual")
    key = secrets.token_bytes(KEY_BYTES)  # the run's own writer key, in memory only
    plant = PlantEmulator(
        plant_cfg,
        well,
        mwd_out,
        surface,
        commands,
        off,
        downlink=downlink,
        lease=lease,
        keys=WriterKeys(shared=key),
        wob_commands=wob_commands,
        drawworks_status=drawworks,
    )
    runtime = ControllerRuntime(
        ctl_cfg,
        mwd_wire,
        surface,
        commands,
        off,
        well=law_well or well,
        downlink=downlink,
        lease=lease,
        command_key=key,
        wob_command=wob_commands,
        drawworks=drawworks,
    )
    statuses: list[dict[str, Any]] = []
    runtime.status_listeners.append(statuses.append)
    period_ns = round(1e9 / ctl_cfg.loop.rate_hz)
    end_ns = int(plant_cfg.scenario.duration_s * 1e9)
    t_ns, seq = 0, 0
    events: list[tuple[float, str]] = []
    ticks = []
    while t_ns < end_ns:
        t_ns += period_ns
        plant.advance_to(t_ns)
        plant.publish_surface()
        plant.publish_lease()
        plant.publish_drawworks()
        if tamper is not None:
            tamper(t_ns, mwd_wire)
        if operator is not None:
            operator(t_ns, runtime.inbox)
        runtime.poll_inputs(t_ns)
        result = runtime.step(t_ns, seq)
        events.extend((t_ns * 1e-9, text) for text in result.events)
        ticks.append(
            (
                t_ns * 1e-9,
                result.command,
                result.z_delayed,
                result.zdot_delayed,
                float(result.source),
                result.z_t_ns * 1e-9,
                runtime.core.setpoint_target,
            )
        )
        plant.poll_commands(seq)
        plant.poll_wob_commands()
        seq += 1
    records = plant.records()
    ticks_array = np.array(ticks, dtype=float).reshape(-1, 7)
    requested = request_in_force(
        records["t"], ticks_array[:, 0], ticks_array[:, 6], ctl_cfg.law.setpoint
    )
    summary = run_metrics(
        records["t"],
        records["bit_speed"],
        records["axial_y"],
        records["surface_torque"],
        requested,
    )
    controller_stats, plant_stats = runtime.stats(), plant.stats()
    summary.update(sensing_summary(controller_stats, plant_stats))
    summary.update(drawworks_summary(controller_stats, plant_stats))
    summary.update(controller=controller_stats, plant=plant_stats)
    if ctl_cfg.operator.script or plant_cfg.formation:
        summary["segments"] = segments(
            records["t"],
            records["bit_speed"],
            records["axial_y"],
            records["surface_torque"],
            ticks_array[:, 0],
            ticks_array[:, 1],
            ctl_cfg.operator.script,
            ctl_cfg.law.setpoint,
            [change.at_s for change in plant_cfg.formation],
            (ticks_array[:, 0], ticks_array[:, 6]),
        )
    return VirtualRun(records, summary, runtime, plant, events, ticks_array, statuses)
