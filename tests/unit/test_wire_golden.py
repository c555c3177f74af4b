"""Golden protocol values, worked out by hand from the DBC file and docs/wire.md, not from
the codecs: every field of every frame lands where the protocol says, and every float a
peer could make non-finite is refused."""

from __future__ import annotations

import math
import struct

import pytest

from rigkit.wire import (
    CAN_ID_BIT_SPEED,
    CAN_ID_LOADS,
    BitMeasurement,
    CanFrame,
    CommandSource,
    DecodedBitSpeed,
    DecodedLoads,
    SurfaceSample,
    TopDriveCommand,
    WireError,
    decode_mwd_frame,
    encode_mwd_frames,
)

# MWD_BitSpeed (id 257): TimestampUs 0|32, BitSpeed 32|16 (0.005, -50), Sequence 48|8,
# Status 56|8.  1.000000 s -> 1_000_000 us = 0x000F4240; 10 rad/s -> (10 + 50) / 0.005 =
# 12000 = 0x2EE0; seq 5; status 0.
SPEED_FRAME = bytes([0x40, 0x42, 0x0F, 0x00, 0xE0, 0x2E, 0x05, 0x00])
# MWD_Loads (id 258): TorqueOnBit 0|16 (1, -32768), WeightOnBit 16|16 (10, 0), Sequence
# 32|8.  1234 N m -> 1234 + 32768 = 34002 = 0x84D2; 50 kN -> 5000 = 0x1388; seq 5.
LOADS_FRAME = bytes([0xD2, 0x84, 0x88, 0x13, 0x05, 0x00, 0x00, 0x00])


def test_can_frames_encode_to_the_dbc_bytes():
    speed, loads = encode_mwd_frames(BitMeasurement(1_000_000_000, 5, 10.0, 1234.0, 50_000.0))
    assert (speed.arbitration_id, bytes(speed.data)) == (257, SPEED_FRAME)
    assert (loads.arbitration_id, bytes(loads.data)) == (258, LOADS_FRAME)
    assert (CAN_ID_BIT_SPEED, CAN_ID_LOADS) == (0x101, 0x102)


def test_can_frames_decode_from_the_dbc_bytes():
    assert decode_mwd_frame(CanFrame(257, SPEED_FRAME)) == DecodedBitSpeed(1_000_000, 10.0, 5, 0)
    assert decode_mwd_frame(CanFrame(258, LOADS_FRAME)) == DecodedLoads(1234.0, 50_000.0, 5)


@pytest.mark.parametrize(
    ("wob", "raw"),
    [
        (50_000.0, 5000),  # inside: kept
        (655_350.0, 0xFFFF),  # the DBC's maximum
        (700_000.0, 0xFFFF),  # above: clipped to it
        (-5.0, 0),  # below zero: clipped to 0
        (12_345.0, 1234),  # 1234.5 raw: the DBC's resolution, 10 N, rounds to even
    ],
)
def test_weight_on_bit_is_clipped_and_quantised_as_the_dbc_says(wob, raw):
    _, loads = encode_mwd_frames(BitMeasurement(0, 0, 1.0, 0.0, wob))
    assert struct.unpack_from("<H", bytes(loads.data), 2)[0] == raw
    assert decode_mwd_frame(loads).weight_on_bit == raw * 10.0


def test_torque_on_bit_is_clipped_at_the_dbc_limits():
    for tob, raw in ((40_000.0, 0xFFFF), (-40_000.0, 0), (0.0, 0x8000)):
        _, loads = encode_mwd_frames(BitMeasurement(0, 0, 1.0, tob, 0.0))
        assert struct.unpack_from("<H", bytes(loads.data), 0)[0] == raw


def test_zenoh_messages_are_the_documented_struct_layout():
    # docs/wire.md: little-endian, packed: magic, version byte, the fields in order
    m = BitMeasurement(-7, 9, 1.5, -2.5, 3.5)
    assert m.encode() == b"SSMW\x01" + struct.pack("<qIddd", -7, 9, 1.5, -2.5, 3.5)
    s = SurfaceSample(11, 1.0, 2.0, 3.0)
    assert s.encode() == b"SSSF\x01" + struct.pack("<qddd", 11, 1.0, 2.0, 3.0)
    c = TopDriveCommand(1, 2, 3.0, 6, 4, 5, 7, b"T" * 16)
    assert c.encode() == b"SSCM\x04" + struct.pack("<qQdBIQI", 1, 2, 3.0, 6, 4, 5, 7) + b"T" * 16


@pytest.mark.parametrize("field", range(3))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_every_float_of_a_measurement_or_surface_sample_must_be_finite(field, bad):
    values = [1.0, 2.0, 3.0]
    values[field] = bad
    with pytest.raises(WireError, match="non-finite"):
        BitMeasurement.decode(b"SSMW\x01" + struct.pack("<qIddd", 0, 0, *values))
    with pytest.raises(WireError, match="non-finite"):
        SurfaceSample.decode(b"SSSF\x01" + struct.pack("<qddd", 0, *values))


def test_command_sources_are_the_documented_numbers():
    # docs/wire.md and wire_schema.json: the source byte of TopDriveCommand
    documented = {
        0: "feedback",
        1: "extrapolated",
        2: "fallback",
        3: "stall_guard",
        4: "startup",
        5: "hold",
        6: "disengaged",
    }
    assert documented == CommandSource.NAMES
    ours = {
        CommandSource.FEEDBACK: 0,
        CommandSource.EXTRAPOLATED: 1,
        CommandSource.FALLBACK: 2,
        CommandSource.STALL_GUARD: 3,
        CommandSource.STARTUP: 4,
        CommandSource.HOLD: 5,
        CommandSource.DISENGAGED: 6,
    }
    assert all(code == number for code, number in ours.items())


def test_the_key_expressions_are_the_documented_ones():
    from rigkit import wire

    assert (wire.KEY_MWD, wire.KEY_SURFACE, wire.KEY_COMMAND) == (
        "stickslip/mwd/bit",
        "stickslip/rig/surface",
        "stickslip/rig/top_drive/command",
    )
    assert (wire.KEY_LEASE, wire.KEY_CLOCK, wire.KEY_MWD_PROBE) == (
        "stickslip/rig/top_drive/lease",
        "stickslip/sim/clock",
        "stickslip/mwd/probe",
    )
    assert (wire.KEY_OPERATOR, wire.KEY_STATUS) == (
        "stickslip/operator/action",
        "stickslip/operator/status",
    )


# MWD_ClockProbe (259) / MWD_ClockReply (260): time 0|32 in us, ProbeId 32|8, Reserved.
# 5 s -> 5_000_000 us = 0x004C4B40; probe 300 -> 300 mod 256 = 44 = 0x2C.
CLOCK_FRAME = bytes([0x40, 0x4B, 0x4C, 0x00, 0x2C, 0x00, 0x00, 0x00])


@pytest.mark.parametrize(("controller", "frame_id"), [(True, 259), (False, 260)])
def test_clock_frames_are_the_dbc_bytes_both_ways(controller, frame_id):
    from rigkit.wire import DecodedClock, encode_clock_frame

    frame = encode_clock_frame(5_000_000_999, 300, controller)  # sub-us dropped, not rounded
    assert (frame.arbitration_id, bytes(frame.data)) == (frame_id, CLOCK_FRAME)
    assert decode_mwd_frame(CanFrame(frame_id, CLOCK_FRAME)) == DecodedClock(
        5_000_000, 44, controller
    )
    wrapped = encode_clock_frame(((1 << 32) + 7) * 1000, 256 + 9, controller)
    assert bytes(wrapped.data)[:5] == bytes([7, 0, 0, 0, 9])  # modulo 2^32 us, 256


def test_sample_times_drop_sub_microseconds_rather_than_round_them():
    speed, _ = encode_mwd_frames(BitMeasurement(1_000_000_999, 5, 10.0, 1234.0, 50_000.0))
    assert bytes(speed.data) == SPEED_FRAME


def test_unwrapping_picks_the_nearest_of_three_wraps_in_whole_nanoseconds():
    from rigkit.wire import unwrap_timestamp_us

    wrap_us = 1 << 32
    reference = 5 * wrap_us * 1000 + 123_456_789  # not a whole microsecond
    got = unwrap_timestamp_us(123_000, reference)
    assert got == 5 * wrap_us * 1000 + 123_000_000 and isinstance(got, int)
    # a sample from just before the wrap, seen just after it: the wrap below
    assert unwrap_timestamp_us(wrap_us - 10, 5 * wrap_us * 1000 + 20_000) == (
        (5 * wrap_us - 10) * 1000
    )
    # a sample from just after the next wrap (the tool's clock ahead): the wrap above
    assert unwrap_timestamp_us(10, (6 * wrap_us - 20) * 1000) == (6 * wrap_us + 10) * 1000


@pytest.mark.parametrize(
    ("cls", "magic", "layout", "fields"),
    [
        (BitMeasurement, b"SSMW", "<qIddd", (0, 0, math.nan, 0.0, 0.0)),
        (SurfaceSample, b"SSSF", "<qddd", (0, math.nan, 0.0, 0.0)),
        (TopDriveCommand, b"SSCM", "<qQdBIQI16s", (0, 0, math.nan, 0, 1, 1, 0, bytes(16))),
    ],
)
def test_a_refusal_names_the_message(cls, magic, layout, fields):
    version = 4 if cls is TopDriveCommand else 1
    with pytest.raises(WireError, match=f"^{cls.__name__}: non-finite"):
        cls.decode(magic + bytes([version]) + struct.pack(layout, *fields))
    with pytest.raises(WireError, match=r"unsupported version 200$"):
        cls.decode(magic + bytes([200]) + struct.pack(layout, *fields))
    with pytest.raises(WireError, match=f"^{cls.__name__}: bad magic"):
        cls.decode(b"XXXX" + bytes([version]) + struct.pack(layout, *fields))


def test_frame_refusals_say_what_was_wrong():
    with pytest.raises(WireError, match="unknown CAN id 0x7ff"):
        decode_mwd_frame(CanFrame(0x7FF, bytes(8)))
    with pytest.raises(WireError, match="MWD_BitSpeed: DLC 5, expected 8"):
        decode_mwd_frame(CanFrame(257, bytes(5)))
