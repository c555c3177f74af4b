"""The controller between its channels: decode, feed the core, publish, trace.

Transport-agnostic: the service gives it Zenoh and CAN channels, the in-process harness
gives it in-memory ones.  Every malformed payload or frame is counted, never raised.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from controller.config import ControllerConfig
from controller.core import ControllerCore, TickResult
from controller.process.stats import DurationHistogram
from controller.telemetry import TraceSink
from controller.wire import (
    MWD_STATUS_OK,
    BitMeasurement,
    CanFrame,
    CommandSource,
    DecodedBitSpeed,
    NonFiniteValueError,
    SurfaceSample,
    TopDriveCommand,
    WireError,
    decode_mwd_frame,
    unwrap_timestamp_us,
)

log = logging.getLogger(__name__)

TRACE_PATHS = (
    "controller/command",
    "controller/u",
    "controller/z_delayed",
    "controller/zdot_delayed",
    "controller/source",
    "controller/latency_ms",
    "controller/lateness_ms",
    "controller/compute_ms",
)


class ControllerRuntime:
    def __init__(
        self,
        config: ControllerConfig,
        mwd: Any,
        surface: Any,
        command: Any,
        trace: TraceSink,
        epoch_ns: int = 0,
    ):
        self.config = config
        self.period_s = 1.0 / config.loop.rate_hz
        self.core = ControllerCore(config.law, config.safety, self.period_s)
        self.mwd = mwd
        self.surface = surface
        self.command_channel = command
        self.trace = trace
        self.epoch_ns = epoch_ns
        self.series = trace.series(TRACE_PATHS)
        self.malformed = 0
        self.loads_frames = 0
        self.frames_received = 0
        self.ticks = 0
        self.last_latency_ms = 0.0
        self.top_drive_speed: float | None = None
        self.measurement_to_command = DurationHistogram(resolution_s=1e-5, limit_s=5.0)
        self._pending_sample_ns: list[int] = []
        self.last_result: TickResult | None = None

    def poll_inputs(self, now_ns: int) -> int:
        """Drain every channel; returns how many MWD items arrived."""
        arrived = 0
        while (item := self.mwd.recv(0.0)) is not None:
            arrived += 1
            self._ingest_mwd(item, now_ns)
        self.frames_received += arrived
        if self.surface is not None:
            while (payload := self.surface.recv(0.0)) is not None:
                try:
                    sample = SurfaceSample.decode(payload)
                except WireError:
                    self.malformed += 1
                    continue
                self.top_drive_speed = sample.top_drive_speed
                self.core.set_initial_speed(sample.top_drive_speed)
        return arrived

    def wait_for_frames(self, expected: int, now_ns: int, timeout_s: float) -> bool:
        """Lockstep: take MWD items until ``expected`` have arrived in all, or time runs out.

        Returns False on a time-out; the missing items are then written off so that a lost
        frame costs one time-out, not one per tick.
        """
        deadline = time.monotonic() + timeout_s
        while self.frames_received < expected and time.monotonic() < deadline:
            item = self.mwd.recv(0.002)
            if item is not None:
                self.frames_received += 1
                self._ingest_mwd(item, now_ns)
        if self.frames_received < expected:
            self.frames_received = expected
            return False
        return True

    def _ingest_mwd(self, item: Any, now_ns: int) -> None:
        if isinstance(item, CanFrame):
            try:
                decoded = decode_mwd_frame(item)
            except WireError:
                self.malformed += 1
                return
            if not isinstance(decoded, DecodedBitSpeed):
                self.loads_frames += 1  # torque and WOB are for the rig display, not the law
                return
            if decoded.status != MWD_STATUS_OK:
                self.core.reject("tool_fault")
                return
            t_sample = unwrap_timestamp_us(decoded.timestamp_us, now_ns)
            z = decoded.bit_speed
        else:
            try:
                m = BitMeasurement.decode(bytes(item))
            except NonFiniteValueError:
                self.core.reject("non_finite")
                return
            except WireError:
                self.malformed += 1
                return
            t_sample, z = m.t_ns, m.bit_speed
        if self.core.ingest(t_sample, z, now_ns):
            self.last_latency_ms = (now_ns - t_sample) * 1e-6
            self._pending_sample_ns.append(t_sample)

    def step(self, now_ns: int, seq: int, lateness_s: float = 0.0) -> TickResult:
        """One control period at ``now_ns``: evaluate, publish, trace."""
        started = time.perf_counter()
        result = self.core.tick(now_ns)
        # a (re)started controller that has not yet heard the top drive's speed stays silent
        # in realtime: the top drive holds its last command, so a restart does not kick it
        silent = (
            result.source == CommandSource.STARTUP
            and self.top_drive_speed is None
            and self.config.loop.mode == "realtime"
        )
        if not silent:
            self.command_channel.send(
                TopDriveCommand(now_ns, seq, result.command, result.source).encode()
            )
        published = now_ns if self.config.loop.mode == "lockstep" else time.monotonic_ns()
        for t_sample in self._pending_sample_ns:
            self.measurement_to_command.add((published - t_sample) * 1e-9)
        self._pending_sample_ns.clear()
        compute = time.perf_counter() - started
        self.ticks += 1
        t_rel = now_ns - self.epoch_ns
        self.series.append(
            t_rel,
            (
                result.command,
                result.u,
                result.z_delayed,
                result.zdot_delayed,
                float(result.source),
                self.last_latency_ms,
                lateness_s * 1e3,
                compute * 1e3,
            ),
        )
        for text in result.events:
            level = "WARN" if text.startswith(("fallback", "stall", "stick")) else "INFO"
            self.trace.event(t_rel, text, level, path="controller/events")
            log.info("%s", text)
        self.last_result = result
        return result

    def resend_last(self, seq: int) -> None:
        """Answer a repeated lockstep tick with the command already computed for it."""
        if self.last_result is not None:
            r = self.last_result
            self.command_channel.send(TopDriveCommand(r.t_ns, seq, r.command, r.source).encode())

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
        }
