"""The wire protocol: every key expression, CAN id and unit, defined once.

Zenoh payloads are fixed-layout little-endian structs behind a 4-byte magic and a
version byte; CAN frames from the MWD tool are described by ``mwd.dbc`` and encoded with
cantools.  Times are integer nanoseconds of the emulation's clock (CLOCK_MONOTONIC in
realtime, the plant's virtual time in lockstep).  Decoding a malformed payload or frame
raises :class:`WireError`; the receiver counts it and carries on.

Units: speeds in rad/s, torques in N m, forces in N, times in ns.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, fields
from functools import lru_cache
from importlib import resources
from typing import Any, ClassVar

KEY_PREFIX = "stickslip"
KEY_MWD = f"{KEY_PREFIX}/mwd/bit"  # BitMeasurement and ClockReply, when the link is Zenoh
KEY_MWD_PROBE = f"{KEY_PREFIX}/mwd/probe"  # ClockProbe, controller to tool
KEY_SURFACE = f"{KEY_PREFIX}/rig/surface"  # SurfaceSample
KEY_COMMAND = f"{KEY_PREFIX}/rig/top_drive/command"  # TopDriveCommand
KEY_LEASE = f"{KEY_PREFIX}/rig/top_drive/lease"  # TopDriveLease, the drive's writer
KEY_WOB_COMMAND = f"{KEY_PREFIX}/rig/drawworks/command"  # WobCommand, under the drive's lease
KEY_DRAWWORKS = f"{KEY_PREFIX}/rig/drawworks/status"  # DrawworksStatus: the hook-load WOB
KEY_CLOCK = f"{KEY_PREFIX}/sim/clock"  # ClockTick (lockstep only)
KEY_OPERATOR = f"{KEY_PREFIX}/operator/action"  # an HMI's action, JSON (controller.operator)
KEY_STATUS = f"{KEY_PREFIX}/operator/status"  # the controller's status, JSON (controller.status)

CAN_ID_BIT_SPEED = 0x101
CAN_ID_LOADS = 0x102
CAN_ID_CLOCK_PROBE = 0x103
CAN_ID_CLOCK_REPLY = 0x104
CAN_ID_WOB_COMMAND = 0x105
DBC_RESOURCE = "mwd.dbc"
MWD_STATUS_OK = 0
SEQUENCE_MODULO_CAN = 256
SEQUENCE_MODULO_ZENOH = 1 << 32  # BitMeasurement.seq is a u32
TIMESTAMP_MODULO_US = 1 << 32

TOP_DRIVE_RANGE = (-50.0, 300.0)


class WireError(ValueError):
    """A payload or frame that does not decode to a valid message."""


class NonFiniteValueError(WireError):
    """A well-formed payload carrying NaN or infinity."""


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise NonFiniteValueError(f"{name}: non-finite value {v!r}")


class _Packed:
    MAGIC: ClassVar[bytes]
    VERSION: ClassVar[int] = 1
    FORMAT: ClassVar[str]

    @classmethod
    def _struct(cls) -> struct.Struct:
        return struct.Struct("<4sB" + cls.FORMAT)

    def _pack(self, *fields: Any) -> bytes:
        return self._struct().pack(self.MAGIC, self.VERSION, *fields)

    def encode(self) -> bytes:
        """The fields in declaration order (the dataclass's)."""
        return self._pack(*(getattr(self, f.name) for f in fields(self)))  # type: ignore[arg-type]

    @classmethod
    def decode(cls, payload: bytes) -> Any:
        return cls(*cls._unpack(payload))

    @classmethod
    def _unpack(cls, payload: bytes) -> tuple[Any, ...]:
        s = cls._struct()
        if len(payload) != s.size:
            raise WireError(f"{cls.__name__}: expected {s.size} bytes, got {len(payload)}")
        magic, version, *fields = s.unpack(payload)
        if magic != cls.MAGIC:
            raise WireError(f"{cls.__name__}: bad magic {magic!r}")
        if version != cls.VERSION:
            raise WireError(f"{cls.__name__}: unsupported version {version}")
        return tuple(fields)


@dataclass(frozen=True)
class BitMeasurement(_Packed):
    """One MWD sample: taken at ``t_ns`` (tool clock), ``seq`` counts samples."""

    MAGIC: ClassVar[bytes] = b"SSMW"
    FORMAT: ClassVar[str] = "qIddd"

    t_ns: int
    seq: int
    bit_speed: float
    torque_on_bit: float
    weight_on_bit: float

    @classmethod
    def decode(cls, payload: bytes) -> BitMeasurement:
        t_ns, seq, z, tob, wob = cls._unpack(payload)
        _finite("BitMeasurement", z, tob, wob)
        return cls(t_ns, seq, z, tob, wob)


@dataclass(frozen=True)
class ClockProbe(_Packed):
    """The controller's clock probe ``probe_id``, sent at ``t_ns`` (controller clock)."""

    MAGIC: ClassVar[bytes] = b"SSPR"
    FORMAT: ClassVar[str] = "qI"

    t_ns: int
    probe_id: int


@dataclass(frozen=True)
class ClockReply(_Packed):
    """The tool's answer to probe ``probe_id``: its clock when the probe arrived."""

    MAGIC: ClassVar[bytes] = b"SSRP"
    FORMAT: ClassVar[str] = "qI"

    tool_ns: int
    probe_id: int


@dataclass(frozen=True)
class SurfaceSample(_Packed):
    """What the rig measures at surface: top-drive speed, string-top speed and torque."""

    MAGIC: ClassVar[bytes] = b"SSSF"
    FORMAT: ClassVar[str] = "qddd"

    t_ns: int
    top_drive_speed: float
    surface_speed: float
    surface_torque: float

    @classmethod
    def decode(cls, payload: bytes) -> SurfaceSample:
        t_ns, omega, speed, torque = cls._unpack(payload)
        _finite("SurfaceSample", omega, speed, torque)
        return cls(t_ns, omega, speed, torque)


@dataclass(frozen=True)
class TopDriveCommand(_Packed):
    """The controller's top-drive speed command for tick ``seq`` at ``t_ns``, from writer
    ``writer`` in its run ``epoch`` (the top drive takes one writer at a time; ``seq``
    grows within an epoch), with the number of clock probes the writer has sent so far
    (``probes``: in lockstep the plant takes them all before it advances, as the
    controller waits for the MWD items a tick announces), and ``tag``: the writer's
    signature of every byte before it (:mod:`rigkit.command_auth`; zeros: unsigned)."""

    MAGIC: ClassVar[bytes] = b"SSCM"
    VERSION: ClassVar[int] = 4
    FORMAT: ClassVar[str] = "qQdBIQI16s"
    TAG_BYTES: ClassVar[int] = 16

    t_ns: int
    seq: int
    omega: float
    source: int  # CommandSource
    writer: int = 0
    epoch: int = 0
    probes: int = 0
    tag: bytes = bytes(16)

    def body(self) -> bytes:
        """The bytes the tag signs: the payload before its tag."""
        return self.encode()[: -self.TAG_BYTES]

    @classmethod
    def decode(cls, payload: bytes) -> TopDriveCommand:
        t_ns, seq, omega, source, writer, epoch, probes, tag = cls._unpack(payload)
        _finite("TopDriveCommand", omega)
        if source not in CommandSource.NAMES:
            raise WireError(f"TopDriveCommand: unknown source {source}")
        return cls(t_ns, seq, omega, source, writer, epoch, probes, tag)


@dataclass(frozen=True)
class WobCommand(_Packed):
    """The controller's weight-on-bit command to the drawworks (its auto-driller's
    setpoint) for tick ``seq``: ``weight_on_bit`` the WOB to hold, ``driller_weight_on_bit``
    the driller's own setpoint, which the drawworks goes back to when the writer falls
    silent.  Admitted only from the writer and epoch that hold the top drive's lease,
    signed like :class:`TopDriveCommand` (``tag``)."""

    MAGIC: ClassVar[bytes] = b"SSWB"
    FORMAT: ClassVar[str] = "qQddIQ16s"
    TAG_BYTES: ClassVar[int] = 16

    t_ns: int
    seq: int
    weight_on_bit: float
    driller_weight_on_bit: float
    writer: int = 0
    epoch: int = 0
    tag: bytes = bytes(16)

    def body(self) -> bytes:
        """The bytes the tag signs: the payload before its tag."""
        return self.encode()[: -self.TAG_BYTES]

    @classmethod
    def decode(cls, payload: bytes) -> WobCommand:
        command = cls(*cls._unpack(payload))
        _finite("WobCommand", command.weight_on_bit, command.driller_weight_on_bit)
        if command.weight_on_bit < 0.0 or command.driller_weight_on_bit < 0.0:
            raise WireError("WobCommand: a negative weight on bit")
        return command


@dataclass(frozen=True)
class DrawworksStatus(_Packed):
    """The drawworks as the rig measures it: the weight on bit from the hook load, the
    WOB it is driving to, and the commands its gateway has refused."""

    MAGIC: ClassVar[bytes] = b"SSDW"
    FORMAT: ClassVar[str] = "qddQ"

    t_ns: int
    weight_on_bit: float
    target: float
    refused: int

    @classmethod
    def decode(cls, payload: bytes) -> DrawworksStatus:
        status = cls(*cls._unpack(payload))
        _finite("DrawworksStatus", status.weight_on_bit, status.target)
        return status


LEASE_FREE, LEASE_HELD, LEASE_DEADMAN = 0, 1, 2
LEASE_STATES = {LEASE_FREE: "free", LEASE_HELD: "held", LEASE_DEADMAN: "deadman"}


@dataclass(frozen=True)
class TopDriveLease(_Packed):
    """The top-drive gateway's writer: who holds the drive (``writer``, ``epoch``), its
    state (free, held, or deadman: the holder went silent and the drive ramps to its safe
    speed), and how many commands it has refused."""

    MAGIC: ClassVar[bytes] = b"SSLS"
    FORMAT: ClassVar[str] = "qIQBQ"

    t_ns: int
    writer: int
    epoch: int
    state: int
    refused: int

    @classmethod
    def decode(cls, payload: bytes) -> TopDriveLease:
        lease = cls(*cls._unpack(payload))
        if lease.state not in LEASE_STATES:
            raise WireError(f"TopDriveLease: unknown state {lease.state}")
        return lease


@dataclass(frozen=True)
class ClockTick(_Packed):
    """Lockstep: the plant's time ``t_ns`` at tick ``seq`` and the MWD items sent so far
    (the controller waits for them, and for the tick's surface sample)."""

    MAGIC: ClassVar[bytes] = b"SSCK"
    FORMAT: ClassVar[str] = "qQQ"

    t_ns: int
    seq: int
    mwd_frames_sent: int


class CommandSource:
    """Where a command came from (carried in TopDriveCommand.source and the trace)."""

    FEEDBACK = 0
    EXTRAPOLATED = 1
    FALLBACK = 2
    STALL_GUARD = 3
    STARTUP = 4
    HOLD = 5
    DISENGAGED = 6  # handed back by the operator: the drive at the operator's speed
    NAMES: ClassVar[dict[int, str]] = {
        0: "feedback",
        1: "extrapolated",
        2: "fallback",
        3: "stall_guard",
        4: "startup",
        5: "hold",
        6: "disengaged",
    }


@lru_cache(maxsize=1)
def mwd_database() -> Any:
    """The cantools database of ``mwd.dbc``."""
    import cantools

    text = resources.files("rigkit").joinpath(DBC_RESOURCE).read_text()
    return cantools.database.load_string(text, database_format="dbc")


@dataclass(frozen=True)
class CanFrame:
    """A CAN frame as the transports carry it."""

    arbitration_id: int
    data: bytes


def _clipped(message: Any, signal: str, value: float) -> float:
    s = message.get_signal_by_name(signal)
    return float(min(max(value, s.minimum), s.maximum))


def encode_mwd_frames(
    m: BitMeasurement, status: int = MWD_STATUS_OK, with_loads: bool = True
) -> list[CanFrame]:
    """The DBC frames of one measurement (the loads frame only ``with_loads``); values are
    clipped into their signals' ranges as the DBC states them, so cantools need not check
    them again."""
    db = mwd_database()
    seq = m.seq % SEQUENCE_MODULO_CAN
    ts_us = (m.t_ns // 1000) % TIMESTAMP_MODULO_US
    speed = db.get_message_by_frame_id(CAN_ID_BIT_SPEED)
    z = _clipped(speed, "BitSpeed", m.bit_speed)
    signals = {"TimestampUs": ts_us, "BitSpeed": z, "Sequence": seq, "Status": status}
    frames = [CanFrame(CAN_ID_BIT_SPEED, speed.encode(signals, strict=False))]
    if with_loads:
        loads = db.get_message_by_frame_id(CAN_ID_LOADS)
        tob = _clipped(loads, "TorqueOnBit", m.torque_on_bit)
        wob = _clipped(loads, "WeightOnBit", m.weight_on_bit)
        values = {"TorqueOnBit": tob, "WeightOnBit": wob, "Sequence": seq, "Reserved": 0}
        frames.append(CanFrame(CAN_ID_LOADS, loads.encode(values, strict=False)))
    return frames


@dataclass(frozen=True)
class DecodedBitSpeed:
    timestamp_us: int
    bit_speed: float
    seq: int
    status: int


@dataclass(frozen=True)
class BitReading:
    """A bit-speed sample as any MWD link delivers it: taken at ``t_ns`` (full ns)."""

    t_ns: int
    seq: int
    bit_speed: float  # NaN for a payload that carried a non-finite value
    status: int


@dataclass(frozen=True)
class DecodedLoads:
    torque_on_bit: float
    weight_on_bit: float
    seq: int


@dataclass(frozen=True)
class DecodedClock:
    """A clock probe (``controller`` True) or reply frame: microseconds modulo 2^32."""

    time_us: int
    probe_id: int
    controller: bool


def encode_clock_frame(time_ns: int, probe_id: int, controller: bool) -> CanFrame:
    """A probe (the controller's clock) or a reply (the tool's clock) as its DBC frame."""
    frame_id = CAN_ID_CLOCK_PROBE if controller else CAN_ID_CLOCK_REPLY
    message = mwd_database().get_message_by_frame_id(frame_id)
    time_key = "ControllerTimeUs" if controller else "ToolTimeUs"
    values = {
        time_key: (time_ns // 1000) % TIMESTAMP_MODULO_US,
        "ProbeId": probe_id % SEQUENCE_MODULO_CAN,
        "Reserved": 0,
    }
    return CanFrame(frame_id, message.encode(values))


def encode_wob_frame(command: WobCommand) -> CanFrame:
    """A WOB command as the DBC's ``Drawworks_WobCommand`` frame, for a drawworks on the
    CAN bus: the values clipped into their signals' ranges; a frame carries no signature
    (8 bytes), so the services send the signed Zenoh message instead."""
    message = mwd_database().get_message_by_frame_id(CAN_ID_WOB_COMMAND)
    values = {
        "WeightOnBit": _clipped(message, "WeightOnBit", command.weight_on_bit),
        "DrillerWeightOnBit": _clipped(
            message, "DrillerWeightOnBit", command.driller_weight_on_bit
        ),
        "Sequence": command.seq % SEQUENCE_MODULO_CAN,
        "Reserved": 0,
    }
    return CanFrame(CAN_ID_WOB_COMMAND, message.encode(values, strict=False))


def decode_wob_frame(frame: CanFrame) -> tuple[float, float, int]:
    """A ``Drawworks_WobCommand`` frame as (WOB, the driller's WOB [N], sequence)."""
    if frame.arbitration_id != CAN_ID_WOB_COMMAND:
        raise WireError(f"not a WOB command: CAN id 0x{frame.arbitration_id:x}")
    message = mwd_database().get_message_by_frame_id(CAN_ID_WOB_COMMAND)
    if len(frame.data) != message.length:
        raise WireError(f"{message.name}: DLC {len(frame.data)}, expected {message.length}")
    values = message.decode(bytes(frame.data), decode_choices=False, scaling=True)
    return (
        float(values["WeightOnBit"]),
        float(values["DrillerWeightOnBit"]),
        int(values["Sequence"]),
    )


def decode_mwd_frame(frame: CanFrame) -> DecodedBitSpeed | DecodedLoads | DecodedClock:
    """Decode one MWD frame; unknown ids, wrong DLC and garbage raise :class:`WireError`."""
    known = (CAN_ID_BIT_SPEED, CAN_ID_LOADS, CAN_ID_CLOCK_PROBE, CAN_ID_CLOCK_REPLY)
    if frame.arbitration_id not in known:
        raise WireError(f"unknown CAN id 0x{frame.arbitration_id:x}")
    message = mwd_database().get_message_by_frame_id(frame.arbitration_id)
    if len(frame.data) != message.length:
        raise WireError(f"{message.name}: DLC {len(frame.data)}, expected {message.length}")
    try:
        values = message.decode(bytes(frame.data), decode_choices=False, scaling=True)
    except Exception as exc:  # cantools raises several types for bad data
        raise WireError(f"{message.name}: {exc}") from None
    if frame.arbitration_id in (CAN_ID_CLOCK_PROBE, CAN_ID_CLOCK_REPLY):
        probe = frame.arbitration_id == CAN_ID_CLOCK_PROBE
        time_us = values["ControllerTimeUs" if probe else "ToolTimeUs"]
        return DecodedClock(int(time_us), int(values["ProbeId"]), probe)
    if frame.arbitration_id == CAN_ID_BIT_SPEED:
        return DecodedBitSpeed(
            int(values["TimestampUs"]),
            float(values["BitSpeed"]),
            int(values["Sequence"]),
            int(values["Status"]),
        )
    return DecodedLoads(
        float(values["TorqueOnBit"]), float(values["WeightOnBit"]), int(values["Sequence"])
    )


def unwrap_timestamp_us(timestamp_us: int, reference_ns: int) -> int:
    """The ns time nearest ``reference_ns`` whose microseconds modulo 2^32 are ``timestamp_us``."""
    ref_us = reference_ns // 1000
    base = ref_us - (ref_us % TIMESTAMP_MODULO_US)
    candidates = (
        base - TIMESTAMP_MODULO_US + timestamp_us,
        base + timestamp_us,
        base + TIMESTAMP_MODULO_US + timestamp_us,
    )
    best = min(candidates, key=lambda c: abs(c - ref_us))
    return best * 1000
