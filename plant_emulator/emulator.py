"""The rig double between its channels: drillstring, top drive, MWD tool, surface signals.

Transport-agnostic like the controller's runtime: the service gives it Zenoh/CAN
channels, the in-process harness in-memory ones.  It speaks the controller's wire
protocol (:mod:`rigkit.wire`).  Time is the run's clock in ns from t = 0, the
instant the bit engages; messages and traces place it with the run's
:class:`~rigkit.process.timebase.Timebase`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import random
import time
from typing import Any

import numpy as np

from plant_emulator import kernel
from plant_emulator.command_gate import CommandGate
from plant_emulator.config import PlantConfig
from plant_emulator.disturbance import bounded_disturbance
from plant_emulator.drawworks import Drawworks
from plant_emulator.mwd import MwdTool
from plant_emulator.stepper import TRACE_COLUMNS, DrillstringStepper, PlantSample
from plant_emulator.top_drive import make_top_drive
from rigkit.command_auth import TAG_BYTES, WriterKeys
from rigkit.process.timebase import Timebase
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import Channel
from rigkit.transport.links import mwd_link
from rigkit.well import Well
from rigkit.wire import (
    ClockReply,
    DrawworksStatus,
    SurfaceSample,
    TopDriveCommand,
    WireError,
    WobCommand,
)


def _signals(sample: PlantSample) -> tuple[float, ...]:
    """The sampled signals, in the order of ``TRACE_COLUMNS[1:]``."""
    return tuple(getattr(sample, name) for name in TRACE_COLUMNS[1:])


log = logging.getLogger(__name__)

TRACE_PATHS = (
    "plant/bit_speed",
    "plant/top_drive_speed",
    "plant/torque_on_bit",
    "plant/axial_y",
    "plant/surface_speed",
    "plant/surface_torque",
    "plant/command",
)
DRAWWORKS_PATHS = ("plant/weight_on_bit", "plant/wob_target", "plant/rop")
RECORD_COLUMNS = TRACE_COLUMNS
DISTURBANCE_CHUNK_S = 60.0
BLOCK_STEPS = 4096  # plant steps one compiled call advances between two looks at the gate
# the kernel's output columns in the order of TRACE_COLUMNS[1:]
_SIGNAL_COLUMNS = [
    kernel.O_Z,
    kernel.O_OMEGA,
    kernel.O_TOB,
    kernel.O_Y,
    kernel.O_SURF_SPEED,
    kernel.O_SURF_TORQUE,
]
_AXIAL = _SIGNAL_COLUMNS.index(kernel.O_Y)


class PlantEmulator:
    def __init__(
        self,
        config: PlantConfig,
        well: Well,
        mwd_channel: Channel[Any],
        surface: Channel[bytes],
        commands: Channel[bytes],
        trace: TraceSink,
        timebase: Timebase | None = None,
        keep_records: bool = True,
        downlink: Channel[Any] | None = None,
        lease: Channel[bytes] | None = None,
        *,
        keys: WriterKeys,
        wob_commands: Channel[bytes] | None = None,
        drawworks_status: Channel[bytes] | None = None,
    ):
        self.config = config
        self.well = well
        s = config.scenario
        self.stepper = DrillstringStepper(well, s.omega0, config.loop.max_step_s)
        self.step_s = self.stepper.grid.step
        self.top_drive = make_top_drive(
            config.top_drive, config.actuator, self.stepper.params, s.omega0
        )
        self.timebase = timebase or Timebase()
        self.mwd = MwdTool(config.mwd, self.timebase.origin_ns)
        self.mwd_channel = mwd_channel
        self.link = mwd_link(config.mwd.transport)
        self.downlink = downlink  # the controller's clock probes
        self.surface = surface
        self.commands = commands
        self.trace = trace
        self.series = trace.series(TRACE_PATHS)
        self.keep_records = keep_records  # the true signals in memory, for .npz and metrics
        self.lease = lease  # the gate's status, for the writers
        self.gate = CommandGate(
            config.gateway,
            keys,
            s.omega0,
            config.actuator.min_speed,
            config.actuator.max_speed,
            1.0 / config.loop.control_rate_hz,
        )
        self._next_lease_ns = 0
        self.drawworks = Drawworks(config.drawworks, well) if config.drawworks.enabled else None
        self.wob_commands = wob_commands
        self.drawworks_status = drawworks_status
        self.drawworks_series = trace.series(DRAWWORKS_PATHS)
        self.wob_stats = WobStats(well.weight_on_bit_n)
        self._drawworks_ns = 0  # the drawworks has been advanced to this instant
        self.wob_commands_applied = 0
        self.wob_ignored = 0
        self.malformed_commands = 0
        self.last_command: TopDriveCommand | None = None
        self.commands_applied = 0
        self.probes_taken = 0
        self.probe_timeouts = 0
        self._chunk = -1
        self._disturbance = np.zeros(0)
        self._records: list[np.ndarray] = []  # rows (t, signals...) in time order
        self._formation = list(config.formation)  # changes still to come, in time order
        self._sensor_rng = random.Random(config.surface.seed)
        self.formation_changes = 0
        first = self.stepper.sample()
        self._record(first)
        self._trace(0, first)

    @property
    def t_ns(self) -> int:
        return round(self.stepper.t * 1e9)

    def _disturbance_at(self, k: int) -> float:
        s = self.config.scenario
        if s.disturbance == 0.0:
            return 0.0
        per_chunk = int(DISTURBANCE_CHUNK_S / self.step_s)
        chunk, i = divmod(k, per_chunk)
        if chunk != self._chunk:
            self._chunk = chunk
            self._disturbance = bounded_disturbance(
                per_chunk, self.step_s, s.disturbance, seed=s.seed * 1_000_003 + chunk
            )
        return float(self._disturbance[i])

    def _record(self, sample: PlantSample) -> None:
        if self.keep_records:  # one step (the start, the deadman): blocks come in _block
            self._records.append(np.array([[sample.t, *_signals(sample)]]))

    def _trace(self, step_ns: int, sample: PlantSample) -> None:
        self.series.append(
            self.timebase.trace(self.timebase.absolute(step_ns)),
            (*_signals(sample), self.top_drive.target),
        )

    def records(self) -> dict[str, np.ndarray]:
        table = np.vstack(self._records) if self._records else np.zeros((0, len(RECORD_COLUMNS)))
        return {name: table[:, j] for j, name in enumerate(RECORD_COLUMNS)}

    def _step_ns(self, k: int) -> int:
        return round(k * self.step_s * 1e9)

    def _last_step_by(self, t_ns: int) -> int:
        """The last plant step at or before ``t_ns`` (1 ns of slack for rounding)."""
        k = int((t_ns + 1) / (self.step_s * 1e9))
        while (k + 1) * self.step_s * 1e9 <= t_ns + 1:
            k += 1
        while k > 0 and k * self.step_s * 1e9 > t_ns + 1:
            k -= 1
        return k

    def advance_to(self, t_ns: int) -> None:
        """Step the drillstring up to ``t_ns`` and send every MWD sample due by then.

        The steps go in blocks, each one compiled call with the drive's target held: the
        same run as step by step (the gate's deadman, a formation change and the
        disturbance's chunks end a block where they fall)."""
        self._take_probes()
        self._advance_drawworks(t_ns)
        last = self._last_step_by(t_ns)
        while self.stepper.step_index < last:
            k = self.stepper.step_index
            self._change_formation(k + 1)
            n = min(last - k, BLOCK_STEPS, self._steps_to_change(k), self._steps_to_chunk(k))
            n = min(n, self._steps_to_deadman(k))
            if n <= 0 or self.gate.deadman_active:
                self._one_step()
            else:
                self._block(k, n)
        self._deliver(t_ns)

    def _one_step(self) -> None:
        self._deadman(self._step_ns(self.stepper.step_index + 1))
        omega = self.top_drive.advance(self.step_s, self.stepper.upgoing_next())
        sample = self.stepper.step(omega, self._disturbance_at(self.stepper.step_index + 1))
        if self.drawworks is not None:
            sample = dataclasses.replace(sample, axial_y=sample.axial_y + self._bounce_shift())
        step_ns = self.t_ns
        self.mwd.observe(step_ns, sample.bit_speed, sample.torque_on_bit, self.weight_on_bit)
        self._record(sample)
        self._trace(step_ns, sample)

    def _block(self, k: int, n: int) -> None:
        """Steps k+1 ... k+n in one compiled call, then their samples, records and trace."""
        disturbance = self._disturbance_block(k + 1, n)
        rows = np.empty((n, kernel.N_OUT))
        self.stepper.drive_block(self.top_drive, disturbance, rows)
        steps = np.arange(k + 1, k + n + 1)
        t_ns = np.rint(steps * self.step_s * 1e9).astype(np.int64)
        self.mwd.observe_block(t_ns, rows[:, kernel.O_Z], rows[:, kernel.O_TOB], self.weight_on_bit)
        signals = rows[:, _SIGNAL_COLUMNS]
        if self.drawworks is not None:
            signals[:, _AXIAL] += self._bounce_shift()
        if self.keep_records:
            self._records.append(np.column_stack([steps * self.step_s, signals]))
        values = np.column_stack([signals, np.full(n, self.top_drive.target)])
        shift = self.timebase.origin_ns - self.timebase.trace_epoch_ns
        self.series.append_block(t_ns + shift, values)

    def _steps_to_deadman(self, k: int) -> int:
        """Steps after ``k`` before the one at which the deadman would start (a block ends
        before it, so that step goes through :meth:`_deadman`)."""
        last = self.gate.last_admit_ns
        if last is None:
            return BLOCK_STEPS
        deadline = last + self.config.gateway.deadman_s * 1e9
        first = int(deadline / (self.step_s * 1e9))  # about the first step beyond it
        while first > k and self._step_ns(first) - last > self.config.gateway.deadman_s * 1e9:
            first -= 1
        return max(0, first - k)

    def _steps_to_chunk(self, k: int) -> int:
        if self.config.scenario.disturbance == 0.0:
            return BLOCK_STEPS
        per_chunk = int(DISTURBANCE_CHUNK_S / self.step_s)
        return per_chunk - (k + 1) % per_chunk or per_chunk

    def _disturbance_block(self, first: int, n: int) -> np.ndarray:
        if self.config.scenario.disturbance == 0.0:
            return np.zeros(n)
        return np.array([self._disturbance_at(first + i) for i in range(n)])

    def _changes_at(self, k: int) -> bool:
        return bool(self._formation) and self._formation[0].at_s * 1e9 <= self._step_ns(k) + 1

    def _steps_to_change(self, k: int) -> int:
        """Steps after ``k`` up to the one before the step the next change comes at."""
        if not self._formation:
            return BLOCK_STEPS
        first = max(k + 1, int(self._formation[0].at_s / self.step_s) - 1)
        while not self._changes_at(first):
            first += 1
        return first - 1 - k

    def _change_formation(self, k: int) -> None:
        """The changes due by step ``k``: the rock under the bit from then on."""
        while self._changes_at(k):
            change = self._formation.pop(0)
            self.well = change.apply(self.well)
            self.stepper.change_bit(self.well)
            if self.drawworks is not None:
                if change.weight_on_bit_n is not None:
                    self.drawworks.jump(change.weight_on_bit_n)
                self.stepper.set_weight_on_bit(self.drawworks.wob, self.drawworks.rop)
            self.formation_changes += 1
            self._event(
                self._step_ns(k),
                "formation: "
                + ", ".join(f"{key} {value:g}" for key, value in change.changes().items()),
            )

    def _bounce_shift(self) -> float:
        """What moves y of (9) to the bit's bounce about the steady penetration of the ROP
        in force: the ROP's equilibrium -c_0 ROP / k_0 moves with the drawworks' WOB, and
        the traces show y about the well's own (unchanged without a drawworks)."""
        assert self.drawworks is not None
        w = self.well
        return (
            w.axial_damping_kg_s
            * (self.drawworks.rop - self.drawworks.nominal_rop)
            / (w.axial_stiffness_kg_s2)
        )

    @property
    def weight_on_bit(self) -> float:
        """The weight on bit now: the drawworks' state, or the well's constant."""
        return self.well.weight_on_bit_n if self.drawworks is None else self.drawworks.wob

    def _advance_drawworks(self, t_ns: int) -> None:
        """The drawworks to ``t_ns`` (its setpoint back to the driller's if the writer of
        the WOB is silent), its WOB and ROP into the model until the next call."""
        dt = max(t_ns - self._drawworks_ns, 0) * 1e-9
        self._drawworks_ns = max(self._drawworks_ns, t_ns)
        dw = self.drawworks
        if dw is None:
            self.wob_stats.add(dt, self.well.weight_on_bit_n, self.well.rate_of_penetration_m_s)
            return
        if dw.commanded and self.gate.wob_writer_silent(t_ns) and dw.release():
            self._event(
                t_ns,
                f"drawworks: the WOB writer is silent, back to the driller's {dw.driller:g} N",
                "WARN",
            )
        dw.follow_log(t_ns * 1e-9)  # the plant's own clock: from the run's start
        dw.advance(dt)
        self.stepper.set_weight_on_bit(dw.wob, dw.rop)
        self.wob_stats.add(dt, dw.wob, dw.rop)
        self.drawworks_series.append(
            self.timebase.trace(self.timebase.absolute(t_ns)), (dw.wob, dw.target, dw.rop)
        )

    def poll_wob_commands(self) -> None:
        """Apply every valid WOB command waiting (the last admitted sets the drawworks)."""
        if self.wob_commands is None:
            return
        while (payload := self.wob_commands.recv(0.0)) is not None:
            try:
                cmd = WobCommand.decode(payload)
            except WireError:
                self.malformed_commands += 1
                continue
            if self.drawworks is None:
                self.wob_ignored += 1
                if self.wob_ignored == 1:
                    self._event(self.t_ns, "WOB command ignored: this rig has no drawworks", "WARN")
                continue
            dw = self.drawworks
            admitted, events = self.gate.admit_wob(
                cmd, self.t_ns, payload[:-TAG_BYTES], dw.settings.holds
            )
            for text in events:
                self._event(self.t_ns, text, "WARN")
            if not admitted:
                continue
            if not dw.commanded:
                self._event(
                    self.t_ns, f"drawworks: WOB commanded by writer {cmd.writer} epoch {cmd.epoch}"
                )
            dw.command(cmd.weight_on_bit, cmd.driller_weight_on_bit)
            self.wob_commands_applied += 1

    def publish_drawworks(self) -> None:
        """The drawworks' status (the hook-load WOB), sent with every surface sample."""
        dw = self.drawworks
        if dw is None or self.drawworks_status is None:
            return
        refused = sum(self.gate.wob_refused.values())
        self.drawworks_status.send(
            DrawworksStatus(self.timebase.absolute(self.t_ns), dw.wob, dw.target, refused).encode()
        )

    def _deadman(self, step_ns: int) -> None:
        for text in self.gate.deadman(step_ns):
            self._event(step_ns, text, "WARN")
        if self.gate.deadman_active:
            self.top_drive.command(self.gate.ramp(self.top_drive.target, self.step_s))

    def _event(self, t_ns: int, text: str, level: str = "INFO") -> None:
        self.trace.event(
            self.timebase.trace(self.timebase.absolute(t_ns)), text, level, path="plant/events"
        )
        log.log(logging.WARNING if level == "WARN" else logging.INFO, "%s", text)

    def publish_lease(self, every_ns: int = 100_000_000) -> None:
        """The gate's status, every ``every_ns`` of plant time (and at once after a change)."""
        if self.lease is None or self.t_ns < self._next_lease_ns:
            return
        self._next_lease_ns = self.t_ns + every_ns
        status = self.gate.status(self.t_ns)
        self.lease.send(
            dataclasses.replace(status, t_ns=self.timebase.absolute(self.t_ns)).encode()
        )

    def _take_probes(self, timeout_s: float = 0.0) -> None:
        """Answer the clock probes waiting on the downlink (the first wait up to ``timeout_s``)."""
        if self.downlink is None:
            return
        while (item := self.downlink.recv(timeout_s)) is not None:
            timeout_s = 0.0
            now = self.timebase.absolute(self.t_ns)
            try:
                probe = self.link.decode_probe(item, now)
            except WireError:
                continue  # the bus's other traffic
            self.probes_taken += 1
            self.mwd.probe(probe.t_ns - self.timebase.origin_ns, probe.probe_id)

    def take_announced_probes(self, timeout_s: float) -> bool:
        """Lockstep: before the model advances, take every clock probe the last command
        counted (its ``probes``), so that a reply's timing does not depend on how fast the
        downlink carried the probe.  False (and counted) if they did not come in time."""
        announced = 0 if self.last_command is None else self.last_command.probes
        deadline = time.monotonic() + timeout_s
        while self.downlink is not None and self.probes_taken < announced:
            left = deadline - time.monotonic()
            if left <= 0.0:
                self.probe_timeouts += 1
                return False
            self._take_probes(left)
        return True

    def _deliver(self, t_ns: int) -> None:
        for m in self.mwd.due(t_ns):
            if isinstance(m, ClockReply):
                self.mwd_channel.send(self.link.encode_reply(m))
                continue
            with_loads = m.seq % self.config.mwd.loads_every == 0
            for item in self.link.encode(m, with_loads):
                self.mwd_channel.send(item)

    def publish_surface(self) -> None:
        """The surface sample the rig's sensors give now: the string-top speed with its
        offset and noise, the torque with its gain and noise (``[surface]``)."""
        s = self.stepper.sample()
        sensor = self.config.surface
        speed_noise = self._sensor_rng.gauss(0.0, sensor.speed_noise_rad_s)
        torque_noise = self._sensor_rng.gauss(0.0, sensor.torque_noise_n_m)
        self.surface.send(
            SurfaceSample(
                self.timebase.absolute(self.t_ns),
                s.top_drive_speed,
                s.surface_speed + sensor.speed_bias_rad_s + speed_noise,
                s.surface_torque * sensor.torque_gain + torque_noise,
            ).encode()
        )

    def poll_commands(self, wanted_seq: int | None = None, timeout: float = 0.0) -> bool:
        """Apply every valid command waiting; True once the one for ``wanted_seq`` came."""
        got = False
        while True:
            payload = self.commands.recv(timeout if not got else 0.0)
            if payload is None:
                return got
            try:
                cmd = TopDriveCommand.decode(payload)
            except WireError:
                self.malformed_commands += 1
                continue
            admitted, events = self.gate.admit(cmd, self.t_ns, payload[:-TAG_BYTES])
            for text in events:
                self._event(self.t_ns, text, "INFO" if admitted else "WARN")
            if events:
                self._next_lease_ns = 0
            if not admitted:
                continue
            if not math.isfinite(cmd.omega):
                self.malformed_commands += 1
                continue
            omega, limited = self.gate.limited(cmd, self.top_drive.target, self.t_ns)
            for text in limited:
                self._event(self.t_ns, text, "WARN")
            if not self.top_drive.command(omega):
                self.malformed_commands += 1
                continue
            self.last_command = cmd
            self.commands_applied += 1
            if wanted_seq is not None and cmd.seq == wanted_seq:
                got = True
            if wanted_seq is None:
                got = True

    def stats(self) -> dict[str, Any]:
        return {
            "mwd_profile": self.config.mwd.profile,
            "steps": self.stepper.step_index,
            "simulated_s": self.stepper.t,
            "commands_applied": self.commands_applied,
            "probe_timeouts": self.probe_timeouts,
            "malformed_commands": self.malformed_commands,
            "actuator_refused": self.top_drive.refused,
            "mwd_sampled": self.mwd.sampled,
            "mwd_probes_answered": self.mwd.probes_answered,
            "mwd_lost": self.mwd.lost,
            "gateway": self.gate.stats(),
            "formation_changes": self.formation_changes,
            "drawworks": {
                "enabled": self.drawworks is not None,
                "commands_applied": self.wob_commands_applied,
                "ignored": self.wob_ignored,
                **self.wob_stats.summary(),
            },
        }


class WobStats:
    """The weight on bit and the ROP over the run, time-weighted (the summary's
    ``wob_mean_n``, ``wob_min_n``, ``rop_mean_m_s``)."""

    def __init__(self, wob: float):
        self.time = self.wob_time = self.rop_time = 0.0
        self.wob_min = self.wob_max = wob

    def add(self, dt: float, wob: float, rop: float) -> None:
        self.time += dt
        self.wob_time += wob * dt
        self.rop_time += rop * dt
        self.wob_min, self.wob_max = min(self.wob_min, wob), max(self.wob_max, wob)

    def summary(self) -> dict[str, float | None]:
        if self.time <= 0.0:
            return {"wob_mean_n": None, "wob_min_n": None, "wob_max_n": None, "rop_mean_m_s": None}
        return {
            "wob_mean_n": self.wob_time / self.time,
            "wob_min_n": self.wob_min,
            "wob_max_n": self.wob_max,
            "rop_mean_m_s": self.rop_time / self.time,
        }
