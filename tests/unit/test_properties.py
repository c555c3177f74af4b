"""Properties that hold for any input (Hypothesis): the wire codecs round-trip and refuse
garbage with a WireError only; the delay line keeps its invariants under any pushes and
queries and fits a straight line exactly; the command limiter always gives a finite,
saturated, rate-limited command.  Expectations come from the DBC as cantools reads it
and from the maths of a fit, not from the code under test."""

from __future__ import annotations

import contextlib
import math
from importlib import resources

import cantools
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.delay_line import EXTRAPOLATED, INTERPOLATED, MIN_FIT_SAMPLES, DelayLine
from controller.safety import CommandLimiter, SafetySettings, limit_command
from rigkit.wire import (
    CAN_ID_BIT_SPEED,
    BitMeasurement,
    CanFrame,
    SurfaceSample,
    TopDriveCommand,
    TopDriveLease,
    WireError,
    decode_mwd_frame,
    encode_mwd_frames,
    unwrap_timestamp_us,
)

PROPERTY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
i64 = st.integers(-(2**63), 2**63 - 1)
u32 = st.integers(0, 2**32 - 1)
u64 = st.integers(0, 2**64 - 1)
DBC = cantools.database.load_string(
    resources.files("rigkit").joinpath("mwd.dbc").read_text(), database_format="dbc"
)
SPEED_SIGNAL = DBC.get_message_by_frame_id(CAN_ID_BIT_SPEED).get_signal_by_name("BitSpeed")
TIMESTAMP_SIGNAL = DBC.get_message_by_frame_id(CAN_ID_BIT_SPEED).get_signal_by_name("TimestampUs")


@PROPERTY
@given(i64, u32, finite, finite, finite)
def test_a_measurement_round_trips(t_ns, seq, z, tob, wob):
    m = BitMeasurement(t_ns, seq, z, tob, wob)
    assert BitMeasurement.decode(m.encode()) == m


@PROPERTY
@given(i64, finite, finite, finite)
def test_a_surface_sample_round_trips(t_ns, omega, v, s):
    sample = SurfaceSample(t_ns, omega, v, s)
    assert SurfaceSample.decode(sample.encode()) == sample


@PROPERTY
@given(i64, u64, finite, st.integers(0, 5), u32, u64, u32)
def test_a_command_round_trips(t_ns, seq, omega, source, writer, epoch, probes):
    command = TopDriveCommand(t_ns, seq, omega, source, writer, epoch, probes)
    assert TopDriveCommand.decode(command.encode()) == command


@PROPERTY
@given(st.binary(max_size=64))
def test_any_payload_decodes_or_is_a_wire_error(payload):
    for cls in (BitMeasurement, SurfaceSample, TopDriveCommand, TopDriveLease):
        try:
            decoded = cls.decode(payload)
        except WireError:
            continue
        for value in vars(decoded).values():  # whatever passes is finite
            assert not (isinstance(value, float) and not math.isfinite(value))


@PROPERTY
@given(st.sampled_from([float("nan"), float("inf"), -float("inf")]), st.integers(0, 2))
def test_a_non_finite_field_is_refused(bad, where):
    values = [1.0, 2.0, 3.0]
    values[where] = bad
    with pytest.raises(WireError):
        BitMeasurement.decode(BitMeasurement(0, 0, *values).encode())
    with pytest.raises(WireError):
        SurfaceSample.decode(SurfaceSample(0, *values).encode())


@PROPERTY
@given(st.integers(0, 2**40), u32, st.floats(SPEED_SIGNAL.minimum, SPEED_SIGNAL.maximum))
def test_a_can_sample_keeps_its_value_to_the_dbc_resolution_and_its_time(t_us, seq, z):
    frame = encode_mwd_frames(BitMeasurement(t_us * 1000, seq, z, 0.0, 0.0))[0]
    decoded = decode_mwd_frame(frame)
    assert abs(decoded.bit_speed - z) <= SPEED_SIGNAL.scale / 2 + 1e-9
    width = 2**TIMESTAMP_SIGNAL.length  # the DBC's own signal width, not the code's constant
    assert decoded.timestamp_us == t_us % width
    # any reference within half the wrap of the true time recovers it exactly
    assert unwrap_timestamp_us(decoded.timestamp_us, t_us * 1000 + 1_000_000) == t_us * 1000


@PROPERTY
@given(st.integers(0, 0x7FF), st.binary(max_size=8))
def test_any_can_frame_decodes_or_is_a_wire_error(can_id, data):
    with contextlib.suppress(WireError):
        decode_mwd_frame(CanFrame(can_id, data))


pushes = st.lists(
    st.tuples(st.integers(0, 2_000_000_000), st.floats(-50, 50)), min_size=0, max_size=80
)


@PROPERTY
@given(pushes, st.lists(st.integers(-100_000_000, 2_100_000_000), max_size=20))
def test_the_delay_line_keeps_its_invariants(samples, queries):
    horizon_ns = 500_000_000
    line = DelayLine(horizon_s=0.5, window_s=0.05, max_extrapolation_s=0.02)
    for t_ns, z in samples:
        line.push(t_ns, z)
        times = line._t
        assert times == sorted(set(times))  # ordered, no instant twice
        assert times[0] >= times[-1] - horizon_ns  # nothing older than the horizon
        assert len(line._z) == len(times)
    for q in queries:
        value = line.evaluate(q)
        assert math.isfinite(value.z) and math.isfinite(value.zdot)
        if value.kind == INTERPOLATED:
            assert value.samples >= MIN_FIT_SAMPLES
            assert line._t[0] <= q <= line._t[-1]
        elif value.kind == EXTRAPOLATED:
            assert 0 < q - line._t[-1] <= 20_000_000


@PROPERTY
@given(
    st.floats(-20, 20),
    st.floats(-50, 50),
    st.integers(0, 3_000_000),
    st.integers(2_000_000, 8_000_000),
    st.integers(0, 90),
)
def test_the_delay_line_fits_a_straight_line_exactly(a, b, t0_ns, period_ns, query_step):
    # z = a + b t: every least-squares polynomial through such samples is the line itself
    line = DelayLine(horizon_s=2.0, window_s=0.1, max_extrapolation_s=0.05)
    times = [t0_ns + k * period_ns for k in range(100)]
    for t in times:
        line.push(t, a + b * t * 1e-9)
    q = t0_ns + query_step * period_ns + period_ns // 3
    value = line.evaluate(q)
    assert value.kind == INTERPOLATED
    assert value.z == pytest.approx(a + b * q * 1e-9, abs=1e-9 * (1 + abs(a) + abs(b)))
    assert value.zdot == pytest.approx(b, abs=1e-6 * (1 + abs(b)))


targets = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-500, 500))


@PROPERTY
@given(
    st.lists(st.tuples(targets, st.floats(1e-4, 0.1), st.floats(-10, 200)), max_size=60),
    st.floats(0.0, 50.0),
    st.floats(60.0, 150.0),
    st.floats(1.0, 200.0),
)
def test_the_limiter_always_gives_a_finite_saturated_rate_limited_command(
    stream, lo, hi, max_acceleration
):
    safety = SafetySettings(min_speed=lo, max_speed=hi, max_acceleration=max_acceleration)
    limiter = CommandLimiter(safety, initial=0.5 * (lo + hi))
    published: float | None = None
    for target, dt, measured in stream:
        limiter.measured(measured)
        # the reference: the measured drive speed until a command is out, then the last one
        reference = limiter.command
        if published is not None:
            assert reference == published  # a measurement moves nothing once commanding
        command = limiter.limit(target, dt)
        limiter.commit(command, True)
        assert math.isfinite(command)
        assert lo <= command <= hi
        assert abs(command - reference) <= max_acceleration * dt * (1 + 1e-12) + 1e-12
        published = command


@PROPERTY
@given(finite, st.floats(0, 100), st.floats(1e-6, 1.0), st.floats(0, 50), st.floats(0, 1e3))
def test_limit_command_is_saturation_then_a_rate_bound(target, previous, dt, lo, acc):
    hi = lo + 100.0
    previous = min(max(previous, lo), hi)
    out = limit_command(target, previous, dt, lo, hi, acc)
    assert lo <= out <= hi
    assert abs(out - previous) <= acc * dt + 1e-9
    if abs(min(max(target, lo), hi) - previous) <= acc * dt:
        assert out == min(max(target, lo), hi)  # within reach: exactly the saturated target
