"""The wire protocol: round trips, malformed payloads and frames, the DBC."""

from __future__ import annotations

import math
import struct

import pytest

from rigkit import wire
from rigkit.wire import (
    BitMeasurement,
    CanFrame,
    ClockTick,
    SurfaceSample,
    TopDriveCommand,
    TopDriveLease,
    WireError,
    decode_mwd_frame,
    encode_mwd_frames,
    unwrap_timestamp_us,
)


@pytest.mark.parametrize(
    "message",
    [
        BitMeasurement(123_456_789, 7, 12.5, 7600.0, 97347.0),
        SurfaceSample(5, 40.0, 39.5, 7000.0),
        TopDriveCommand(99, 3, 37.5, 0),
        TopDriveCommand(99, 2**64 - 1, 37.5, 5, 2**32 - 1, 2**64 - 1, 2**32 - 1),
        TopDriveCommand(99, 3, 37.5, 0, 1, 7, 0, bytes(range(16))),  # with its tag
        TopDriveLease(7, 3, 1_700_000_000_000_000_000, 2, 12),
        ClockTick(10_000_000, 1, 42),
    ],
)
def test_round_trip(message):
    assert type(message).decode(message.encode()) == message


def test_a_commands_signed_bytes_are_its_payload_before_the_tag():
    cmd = TopDriveCommand(99, 3, 37.5, 0, 1, 7, 0, b"\xff" * 16)
    payload = cmd.encode()
    assert cmd.body() == payload[:-16] and len(payload) == 5 + 8 + 8 + 8 + 1 + 4 + 8 + 4 + 16
    assert cmd.body() == TopDriveCommand(99, 3, 37.5, 0, 1, 7, 0).body()  # the tag left out


def test_malformed_payloads_are_refused():
    good = BitMeasurement(1, 1, 1.0, 1.0, 1.0).encode()
    with pytest.raises(WireError, match="bytes"):
        BitMeasurement.decode(good[:-1])
    with pytest.raises(WireError, match="magic"):
        BitMeasurement.decode(b"XXXX" + good[4:])
    with pytest.raises(WireError, match="version"):
        BitMeasurement.decode(good[:4] + b"\x09" + good[5:])
    with pytest.raises(WireError, match="magic"):
        TopDriveCommand.decode(SurfaceSample(1, 1.0, 1.0, 1.0).encode().ljust(62, b"\0"))
    nan = struct.pack("<4sBqIddd", b"SSMW", 1, 1, 1, math.nan, 0.0, 0.0)
    with pytest.raises(WireError, match="non-finite"):
        BitMeasurement.decode(nan)
    with pytest.raises(WireError, match="non-finite"):
        TopDriveCommand.decode(
            struct.pack("<4sBqQdBIQI16s", b"SSCM", 4, 0, 0, math.inf, 0, 1, 1, 0, bytes(16))
        )
    with pytest.raises(WireError, match="bytes"):  # a version-2 command, without probes
        TopDriveCommand.decode(struct.pack("<4sBqQdBIQ", b"SSCM", 2, 0, 0, 1.0, 0, 1, 1))
    with pytest.raises(WireError, match="bytes"):  # a version-3 command, without its tag
        TopDriveCommand.decode(struct.pack("<4sBqQdBIQI", b"SSCM", 3, 0, 0, 1.0, 0, 1, 1, 0))
    v3_fields_and_a_tag = struct.pack("<4sBqQdBIQI16s", b"SSCM", 3, 0, 0, 1.0, 0, 1, 1, 0, b"")
    with pytest.raises(WireError, match="version"):
        TopDriveCommand.decode(v3_fields_and_a_tag)
    with pytest.raises(WireError, match="source"):
        TopDriveCommand.decode(
            struct.pack("<4sBqQdBIQI16s", b"SSCM", 4, 0, 0, 1.0, 7, 1, 1, 0, bytes(16))
        )
    with pytest.raises(WireError, match="state"):
        TopDriveLease.decode(struct.pack("<4sBqIQBQ", b"SSLS", 1, 0, 1, 1, 3, 0))


def test_keys_are_defined_once_under_one_prefix():
    keys = [wire.KEY_MWD, wire.KEY_SURFACE, wire.KEY_COMMAND, wire.KEY_CLOCK]
    assert len(set(keys)) == 4
    assert all(k.startswith(wire.KEY_PREFIX + "/") for k in keys)


def test_dbc_describes_the_mwd_frames():
    db = wire.mwd_database()
    assert db.get_message_by_name("MWD_BitSpeed").frame_id == wire.CAN_ID_BIT_SPEED
    assert db.get_message_by_name("MWD_Loads").frame_id == wire.CAN_ID_LOADS
    assert db.get_message_by_name("MWD_BitSpeed").get_signal_by_name("BitSpeed").scale == 0.005


def test_can_round_trip_quantises_as_the_dbc_says():
    m = BitMeasurement(1_234_567_000, 300, 12.3456, 7600.4, 97347.0)
    speed, loads = encode_mwd_frames(m)
    a = decode_mwd_frame(speed)
    b = decode_mwd_frame(loads)
    assert isinstance(a, wire.DecodedBitSpeed)
    assert isinstance(b, wire.DecodedLoads)
    assert a.bit_speed == pytest.approx(12.345, abs=0.0026)
    assert a.seq == b.seq == 300 % 256
    assert a.timestamp_us == 1_234_567
    assert b.torque_on_bit == pytest.approx(7600.0, abs=1.0)


def test_out_of_range_values_are_clipped_on_encode():
    # the limits as the DBC file states them: BitSpeed [-50|277.675], TorqueOnBit
    # [-32768|32767], WeightOnBit [0|655350]
    speed, loads = encode_mwd_frames(BitMeasurement(0, 1, 1e6, 1e9, -5.0))
    assert decode_mwd_frame(speed).bit_speed == pytest.approx(277.675, abs=0.0026)
    assert decode_mwd_frame(loads).torque_on_bit == pytest.approx(32767.0)
    assert decode_mwd_frame(loads).weight_on_bit == 0.0
    low, _ = encode_mwd_frames(BitMeasurement(0, 1, -1e6, -1e9, 1e9))
    assert decode_mwd_frame(low).bit_speed == pytest.approx(-50.0, abs=0.0026)


@pytest.mark.parametrize(
    "frame",
    [
        CanFrame(0x7FF, bytes(8)),
        CanFrame(wire.CAN_ID_BIT_SPEED, bytes(5)),
        CanFrame(wire.CAN_ID_LOADS, bytes(9)),
        CanFrame(wire.CAN_ID_BIT_SPEED, b""),
    ],
)
def test_malformed_frames_are_refused(frame):
    with pytest.raises(WireError):
        decode_mwd_frame(frame)


def test_timestamp_unwraps_across_the_32_bit_wrap():
    wrap_ns = wire.TIMESTAMP_MODULO_US * 1000
    t = 3 * wrap_ns + 500_000  # just after a wrap
    low = (t // 1000) % wire.TIMESTAMP_MODULO_US
    assert unwrap_timestamp_us(low, reference_ns=t + 20_000_000) == t
    before = 3 * wrap_ns - 1_000_000  # just before it, seen after it
    low = (before // 1000) % wire.TIMESTAMP_MODULO_US
    assert unwrap_timestamp_us(low, reference_ns=3 * wrap_ns + 5_000_000) == before


def test_unwrap_takes_the_nearest_wrap_when_the_reference_is_just_past_half_the_range():
    modulo_us = 2**32
    # 1 s past half the range: the next wrap is 2 s nearer than the last one
    reference_ns = (modulo_us // 2 + 1_000_000) * 1000
    assert unwrap_timestamp_us(0, reference_ns) == modulo_us * 1000
    # 1 s short of half: the last one is nearer
    assert unwrap_timestamp_us(0, (modulo_us // 2 - 1_000_000) * 1000) == 0
