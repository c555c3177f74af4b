"""The controller between its channels: decode, feed the core, publish, trace.

Transport-agnostic: the service gives it Zenoh and CAN channels, the in-process harness
gives it in-memory ones.  Every malformed payload or frame is counted, never raised.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import secrets
import time
from collections import defaultdict, deque
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from controller.clock_sync import ToolClock
from controller.config import ControllerConfig
from controller.core import ControllerCore, TickResult
from controller.operator import STATES, OperatorInbox, OperatorScript
from controller.safety import RateLimit, SequenceCheck
from controller.status import OperatorCounts, StatusMonitor
from controller.wob import WobAssist
from rigkit.command_auth import KEY_BYTES, signed_payload
from rigkit.events import DecadeReport, Event, EventKind, kind_of
from rigkit.process.stats import LOOP_HISTOGRAM, DurationHistogram
from rigkit.process.timebase import Timebase
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import Channel
from rigkit.transport.links import ClockReading, mwd_link
from rigkit.well import Well
from rigkit.wire import (
    LEASE_HELD,
    BitReading,
    CommandSource,
    DecodedLoads,
    DrawworksStatus,
    SurfaceSample,
    TopDriveCommand,
    TopDriveLease,
    WireError,
    WobCommand,
)

log = logging.getLogger(__name__)
M = TypeVar("M", SurfaceSample, TopDriveLease, DrawworksStatus)

TRACE_PATHS = (
    "controller/command",
    "controller/u",
    "controller/z_delayed",
    "controller/zdot_delayed",
    "controller/source",
    "controller/latency_ms",
    "controller/lateness_ms",
    "controller/compute_ms",
    "controller/request",
)
WOB_PATHS = ("controller/wob_command", "controller/wob_driller", "controller/request_floor")
SAMPLE_LATENCY_PATH = "controller/sample_latency_ms"
REFRAME_NS = 10_000_000  # the tool clock's estimate moved this much: a new frame for the gate
STATUS_PATHS = (
    "controller/ssi",
    "controller/stick_fraction",
    "controller/stick_slip_floor",
    "controller/state",
    "controller/alarms_active",
)


def _said_through(event: str, origin: str) -> str:
    """An operator's event naming the interface and user it came through."""
    text = event.replace("operator:", f"operator ({origin}):", 1)
    return event.reworded(text) if isinstance(event, Event) else text


class ControllerRuntime:
    def __init__(
        self,
        config: ControllerConfig,
        mwd: Channel[Any],
        surface: Channel[bytes] | None,
        command: Channel[bytes],
        trace: TraceSink,
        timebase: Timebase | None = None,
        well: Well | None = None,
        downlink: Channel[Any] | None = None,
        lease: Channel[bytes] | None = None,
        command_key: bytes | None = None,
        wob_command: Channel[bytes] | None = None,
        drawworks: Channel[bytes] | None = None,
    ):
        self.config = config
        self.writer = config.command.writer_id
        # no key given: one of its own, which no gateway knows (a runtime nobody drives by)
        self.command_key = command_key or secrets.token_bytes(KEY_BYTES)
        self.epoch = time.time_ns()  # this run of the writer
        self.lease = lease  # the top-drive gateway's status: who holds the drive
        self._gateway_refusals = DecadeReport()
        self.period_s = 1.0 / config.loop.rate_hz
        self.core = ControllerCore(
            config.law,
            config.safety,
            self.period_s,
            silent_until_heard=config.loop.mode == "realtime",
            well=well,
            operator=config.operator,
        )
        self.wob = WobAssist(config.wob, self.core.law.context.well.weight_on_bit_n)
        self.wob_channel = wob_command  # the WOB command to the drawworks
        self.drawworks = drawworks  # the drawworks' status: the hook-load WOB
        self.script = OperatorScript(config.operator.script)
        self.inbox = OperatorInbox()  # actions from the live interfaces
        self.monitor = StatusMonitor(
            config.status, config.alarms, self.period_s, config.law.stick_threshold
        )
        self.status_listeners: list[Callable[[dict[str, Any]], None]] = []
        self.operator_taken = 0
        self.operator_refused = 0
        self.operator_delay = DurationHistogram(resolution_s=1e-4, limit_s=10.0)
        self.last_operator_event = ""
        # more sources of operator actions, polled every period (their refusals as events)
        self.operator_inputs: list[Callable[[], list[str]]] = []
        self.mwd = mwd
        self.link = mwd_link(config.mwd.transport)
        self.sequence = SequenceCheck(self.link.sequence_modulo)
        self.rate = RateLimit(config.safety.mwd_max_rate_hz)
        self.downlink = downlink  # clock probes to the tool (None: the tool is not asked)
        # replies are read at the loop's ticks: up to a period late, which the round-trip
        # filter must allow for
        slack = self.period_s + config.clock.rtt_slack_s
        self.clock = ToolClock(dataclasses.replace(config.clock, rtt_slack_s=slack))
        self._clock_started = False
        self._waiting: deque[tuple[BitReading, int]] = deque(maxlen=config.clock.max_pending)
        self._sample_offset_ns: int | None = None  # controller minus tool, as last applied
        self._events: list[str] = []
        self.surface = surface
        self.command_channel = command
        self.trace = trace
        self.timebase = timebase or Timebase()
        self.series = trace.series(TRACE_PATHS)
        self.wob_series = trace.series(WOB_PATHS) if config.wob.mode != "off" else None
        self.status_series = trace.series(STATUS_PATHS)
        # per accepted sample: its latency, so that a review counts what the summary counts
        self.sample_series = trace.series((SAMPLE_LATENCY_PATH,))
        self.compute = DurationHistogram(*LOOP_HISTOGRAM)  # as traced
        self.malformed = 0
        self.loads_frames = 0
        self.frames_received = 0
        self.last_surface_ns = -1
        self.ticks = 0
        self.last_latency_ms = 0.0
        self.measurement_to_command = DurationHistogram(resolution_s=1e-5, limit_s=5.0)
        self._pending_sample_ns: list[int] = []
        self.last_result: TickResult | None = None
        self._refusal_reports: defaultdict[str, DecadeReport] = defaultdict(DecadeReport)

    def poll_inputs(self, now_ns: int) -> int:
        """Drain every channel, surface first; returns how many MWD items arrived."""
        self._drain_surface(now_ns)
        arrived = 0
        while (item := self.mwd.recv(0.0)) is not None:
            arrived += 1
            self._ingest_mwd(item, now_ns)
        self.frames_received += arrived
        return arrived

    @property
    def waiting_for_clock(self) -> int:
        """Samples kept until the tool's clock is known."""
        return len(self._waiting)

    def probe_clock(self, now_ns: int) -> None:
        if not self._clock_started:
            self.clock.start_ns = now_ns
            self._clock_started = True
        if self.downlink is None:
            return
        probe = self.clock.due_probe(now_ns)
        if probe is not None:
            self.downlink.send(self.link.encode_probe(probe))

    def _decoded(self, channel: Channel[bytes] | None, message: type[M]) -> Iterator[M]:
        """Every ``message`` waiting on ``channel``; malformed payloads are counted."""
        if channel is None:
            return
        while (payload := channel.recv(0.0)) is not None:
            try:
                decoded = message.decode(payload)
            except WireError:
                self.malformed += 1
                continue
            yield decoded

    def _drain_lease(self) -> None:
        for lease in self._decoded(self.lease, TopDriveLease):
            holder = (lease.writer, lease.epoch)
            standby = lease.state == LEASE_HELD and holder != (self.writer, self.epoch)
            if standby and not self.core.standby:
                self._events.append(
                    Event(
                        f"standby: the top drive is held by writer {lease.writer} "
                        f"epoch {lease.epoch}; our commands are refused",
                        EventKind.WRITER,
                    )
                )
            elif self.core.standby and not standby:
                self._events.append(
                    Event("the top drive's lease is free: commanding again", EventKind.WRITER)
                )
            self.core.standby = standby
            if self._gateway_refusals.due(lease.refused):
                self._events.append(
                    Event(
                        f"the top drive has refused {lease.refused} commands (writer "
                        f"{lease.writer} holds it): another writer, a forged or a replayed one",
                        EventKind.WRITER,
                    )
                )

    def _drain_surface(self, now_ns: int) -> None:
        self._drain_lease()
        for status in self._decoded(self.drawworks, DrawworksStatus):
            if self.wob.mode != "off":
                self.wob.observe(status.weight_on_bit, now_ns)
        for sample in self._decoded(self.surface, SurfaceSample):
            self.last_surface_ns = max(self.last_surface_ns, sample.t_ns)
            self.core.observe_surface(
                sample.top_drive_speed, sample.surface_speed, sample.surface_torque, now_ns
            )

    def wait_for(self, mwd_expected: int, now_ns: int, timeout_s: float) -> bool:
        """Lockstep: take items until the tick's MWD items and its surface sample (the first
        taken after the previous tick) have arrived, or time runs out.

        Returns False on a time-out; the missing MWD items are then written off so that a
        lost item costs one time-out, not one per tick.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            self._drain_surface(now_ns)
            while self.frames_received < mwd_expected and (item := self.mwd.recv(0.0)) is not None:
                self.frames_received += 1
                self._ingest_mwd(item, now_ns)
            previous = self.core.last_tick_ns
            surface_in = self.surface is None or self.last_surface_ns > (previous or -1)
            if self.frames_received >= mwd_expected and surface_in:
                return True
            if time.monotonic() >= deadline:
                self.frames_received = max(self.frames_received, mwd_expected)
                return False
            if self.frames_received < mwd_expected:
                item = self.mwd.recv(0.002)
                if item is not None:
                    self.frames_received += 1
                    self._ingest_mwd(item, now_ns)
            else:
                time.sleep(0.0002)

    def _ingest_mwd(self, item: Any, now_ns: int) -> None:
        try:
            reading = self.link.decode(item, now_ns)
        except WireError:
            self.malformed += 1
            return
        if isinstance(reading, DecodedLoads):
            self.loads_frames += 1  # torque and WOB are for the rig display, not the law
            return
        if isinstance(reading, ClockReading):
            self._events.extend(self.clock.on_reply(reading.tool_ns, reading.probe_id, now_ns))
        else:
            if not self.rate.allow(now_ns):
                self.core.reject("over_rate")
                return
            # a value refused whatever its instant is refused at once: it takes no sequence
            # number and does not wait for the clock
            refused = self.core.gate.value_refusal(reading.bit_speed, reading.status)
            if refused is None and reading.seq >= 0:
                refused = self.sequence.refusal(reading.seq, now_ns)
            if refused is not None:
                self.core.reject(refused)
                return
            self._events.extend(self.clock.on_sample(reading.t_ns, now_ns))
            if len(self._waiting) == self._waiting.maxlen:
                self.core.reject("clock_unknown")  # the oldest waiting sample goes
            self._waiting.append((reading, now_ns))
        rough = not self.clock.reliable  # fused sensing tolerates a rough clock
        if not rough or (self.core.settings.sensing == "fused" and self.clock.placed):
            while self._waiting:
                self._take(*self._waiting.popleft(), now_ns, rough)

    def _take(self, reading: BitReading, arrival_ns: int, now_ns: int, rough: bool) -> None:
        """A sample on the controller's clock (``rough``: on an estimate not yet reliable),
        through the core's checks."""
        t_ns = self.clock.to_controller(reading.t_ns, now_ns, rough)
        assert t_ns is not None
        offset = t_ns - reading.t_ns
        if self._sample_offset_ns is not None and abs(offset - self._sample_offset_ns) > REFRAME_NS:
            self.core.gate.reframe()
        self._sample_offset_ns = offset
        if self.core.ingest(t_ns, reading.bit_speed, arrival_ns, reading.status):
            self.last_latency_ms = (arrival_ns - t_ns) * 1e-6
            self._pending_sample_ns.append(t_ns)
            self.sample_series.append(self.timebase.trace(arrival_ns), (self.last_latency_ms,))

    def step(self, now_ns: int, seq: int, lateness_s: float = 0.0) -> TickResult:
        """One control period at ``now_ns``: probe the tool's clock when due, evaluate,
        publish, trace."""
        started = time.perf_counter()
        self.probe_clock(now_ns)
        self._take_operator_actions(now_ns)
        self._events += self._assist_with_wob(now_ns)
        result = self.core.tick(now_ns)
        self._report_refusals()
        if self._events:
            result.events[:0] = self._events
            self._events = []
        if result.published:
            self._send_wob_command(seq, result)
            self._send_command(seq, result)
        published = now_ns if self.config.loop.mode == "lockstep" else time.monotonic_ns()
        for t_sample in self._pending_sample_ns:
            self.measurement_to_command.add((published - t_sample) * 1e-9)
        self._pending_sample_ns.clear()
        compute = time.perf_counter() - started
        self.compute.add(compute)
        self.ticks += 1
        t_rel = self.timebase.trace(now_ns)
        # lockstep has no deadline to be late for: no lateness, rather than zeros
        lateness_ms = math.nan if self.config.loop.mode == "lockstep" else lateness_s * 1e3
        self.series.append(
            t_rel,
            (
                result.command,
                result.u,
                result.z_delayed,
                result.zdot_delayed,
                float(result.source),
                self.last_latency_ms,
                lateness_ms,
                compute * 1e3,
                self.core.setpoint_target,
            ),
        )
        self.monitor.observe(result.z_delayed, self.core.state, self.core.setpoint)
        if self.monitor.due(self.ticks - 1):
            result.events.extend(self._report_status(t_rel, now_ns, result))
        for text in result.events:
            kind = kind_of(text)
            self.trace.event(t_rel, text, kind.level, path=f"controller/events/{kind}")
            log.info("%s", text)
        self.last_result = result
        return result

    def _take_operator_actions(self, now_ns: int) -> None:
        """The script's actions that are due, then what the live interfaces sent."""
        t_s = (now_ns - self.timebase.origin_ns) * 1e-9
        for action in self.script.due(t_s):
            self._events += self._apply(action, "script", t_s)
        for poll in self.operator_inputs:
            self._events += poll()
        for submitted in self.inbox.drain():
            self.operator_delay.add((time.monotonic_ns() - submitted.at_ns) * 1e-9)
            self._events += self._apply(submitted.action, submitted.origin, t_s)
        for text, origin in self.inbox.drain_refusals():  # refused by the interface itself
            event = _said_through(Event(text, EventKind.REFUSED), origin)
            self.operator_refused += 1
            self.last_operator_event = event
            self._events.append(event)

    def _assist_with_wob(self, now_ns: int) -> list[str]:
        """``[wob]``: the law's friction at the WOB the rig reads, the WOB command of this
        period and the lowest request the law is given (:mod:`controller.wob`)."""
        if self.wob.mode == "off":
            return []
        self.core.read_weight_on_bit(self.wob.weight_on_bit(), now_ns)
        friction, impedance = self.core.friction(), self.core.impedance
        dt = self.core.since_last_tick_s(now_ns)
        z = self.last_result.z_delayed if self.last_result is not None else math.nan
        if self.core.engaged and self.monitor.drilling:
            self.wob.observe_bit(now_ns, z)
        request = self.core.setpoint_target
        settled = self.wob.settled(now_ns, z, request, self.core.ramp_done)
        events = self.wob.update(
            now_ns, dt, friction, impedance, request, settled, self.core.setpoint
        )
        self.core.request_floor = self.wob.lowest_request(friction, impedance)
        if self.wob_series is not None:
            self.wob_series.append(
                self.timebase.trace(now_ns),
                (self.wob.command, self.wob.driller, self.core.request_floor),
            )
        return events

    def _send_wob_command(self, seq: int, result: TickResult) -> None:
        """The WOB command of ``result``'s tick (``[wob]`` advise or command), signed."""
        if self.wob.mode == "off" or self.wob_channel is None:
            return
        command = WobCommand(
            result.t_ns, seq, self.wob.command, self.wob.driller, self.writer, self.epoch
        )
        self.wob_channel.send(signed_payload(command, self.command_key))
        self.wob.commands_sent += 1

    def _apply(self, action: Any, origin: str, t_s: float) -> list[str]:
        if action.wob_n is not None:
            events = self.wob.set_driller(action.wob_n)
        elif action.acknowledge is not None:
            events = self.monitor.alarms.acknowledge(t_s, action.acknowledge, origin)
        else:
            events = self.core.apply(action)
        if origin != "script":
            events = [_said_through(e, origin) for e in events]
        refused = any(kind_of(e) == EventKind.REFUSED for e in events)
        self.operator_refused += refused
        self.operator_taken += not refused
        self.last_operator_event = events[-1] if events else ""
        return events

    def _report_status(self, t_rel: int, now_ns: int, result: TickResult) -> list[str]:
        """The driller's status this status period: traced, handed to the listeners."""
        clock = self.clock.summary(now_ns)
        t_s = (now_ns - self.timebase.origin_ns) * 1e-9
        operator = OperatorCounts(
            **self._operator_counts(),
            last_event=self.last_operator_event,
            delay_ms_max=self.operator_delay.maximum * 1e3 if self.operator_delay.count else None,
        )
        status, events = self.monitor.report(
            t_s,
            now_ns,
            self.core,
            result,
            clock,
            self.waiting_for_clock,
            operator,
            self.ticks,
            self.wob,
        )
        nan = math.nan
        self.status_series.append(
            t_rel,
            (
                nan if status.ssi is None else status.ssi,
                nan if status.stick_fraction is None else status.stick_fraction,
                status.stick_slip_floor_rad_s,
                float(STATES.index(self.core.state)),
                float(status.alarms_active),
            ),
        )
        published = status.as_dict()
        for listener in self.status_listeners:
            try:
                listener(published)
            except Exception:  # an HMI's failure must not stop the loop
                log.exception("a status listener failed")
        return events

    def _operator_counts(self) -> dict[str, int]:
        return {
            "taken": self.operator_taken,
            "refused": self.operator_refused,
            "dropped": self.inbox.dropped,
        }

    def _report_refusals(self) -> None:
        """An event when the count of refused inputs of a kind reaches 1, 10, 100, ...:
        every kind is in the trace, and a flood makes a handful of events, not a flood."""
        counts = {**self.core.rejected, "malformed": self.malformed}
        counts["implausible_surface"] = self.core.implausible_surface
        for reason, count in counts.items():
            if self._refusal_reports[reason].due(count):
                self._events.append(
                    Event(f"refused inputs: {count} {reason}", EventKind.REFUSED_INPUTS, reason)
                )

    def resend_last(self, seq: int) -> None:
        """Answer a repeated lockstep tick with the command already computed for it."""
        if self.last_result is not None:
            self._send_command(seq, self.last_result)

    def _send_command(self, seq: int, result: TickResult) -> None:
        """The top-drive command of ``result`` for tick ``seq``, with the clock probes sent
        so far (lockstep: the plant takes them before it advances)."""
        command = TopDriveCommand(
            result.t_ns,
            seq,
            result.command,
            result.source,
            self.writer,
            self.epoch,
            self.clock.probes_sent,
        )
        self.command_channel.send(signed_payload(command, self.command_key))

    def stats(self) -> dict[str, Any]:
        counters = self.core.counters()
        return {
            **counters,
            "ticks": self.ticks,
            "malformed": self.malformed,
            "loads_frames": self.loads_frames,
            "mwd_items_received": self.frames_received,
            "measurement_to_command_ms": self.measurement_to_command.summary(),
            "source_names": CommandSource.NAMES,
            "tool_clock": self.clock.summary(self.core.last_tick_ns or 0),
            "mwd_waiting_for_clock": self.waiting_for_clock,
            "mwd_sequence": {"gaps": self.sequence.gaps, "reordered": self.sequence.reordered},
            "writer": {"id": self.writer, "epoch": self.epoch, "standby": self.core.standby},
            "operator": {**self._operator_counts(), "delay_ms": self.operator_delay.summary()},
            "alarms": {
                a.name: {"raised": a.raised_count, "state": a.state}
                for a in self.monitor.alarms.alarms.values()
            },
            "state": self.core.state,
            "wob": self.wob.stats(),
            "stick_slip_floor_rad_s": self.monitor.last_floor,
        }
