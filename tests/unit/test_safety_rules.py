"""Each rule of :mod:`controller.safety` at its boundary: the exact nanosecond, rad/s or
sample where it must change its answer, from the rule as documented (the settings' units,
the CAN sequence width, the tool's rate), and every reason a fallback gives."""

from __future__ import annotations

import math

import pytest

from controller.delay_line import EXTRAPOLATED, GAP, INTERPOLATED, LATE, UNAVAILABLE, DelayedValue
from controller.safety import (
    IMPLAUSIBLE,
    JUMP_FLOOD_COUNT,
    JUMP_MARGIN_RAD_S,
    MWD_IMPLAUSIBLE,
    MWD_JUMPS,
    MWD_STUCK,
    SURFACE_SILENT,
    CommandLimiter,
    FallbackPolicy,
    JumpFlood,
    MeasurementGate,
    RateLimit,
    SafetySettings,
    SequenceCheck,
    StuckSignal,
)
from rigkit.settings import SettingsError
from rigkit.wire import MWD_STATUS_OK, CommandSource

S = 1_000_000_000  # ns
MS = 1_000_000


# --- the measurement gate ------------------------------------------------------------------


def _gate(**safety) -> MeasurementGate:
    return MeasurementGate(SafetySettings(**safety), horizon_ns=2 * S)


@pytest.mark.parametrize(
    ("value", "status", "reason"),
    [
        (-10.0, MWD_STATUS_OK, None),  # the range's ends are in range
        (250.0, MWD_STATUS_OK, None),
        (-10.001, MWD_STATUS_OK, "out_of_range"),
        (250.001, MWD_STATUS_OK, "out_of_range"),
        (math.nan, MWD_STATUS_OK, "non_finite"),
        (math.inf, MWD_STATUS_OK, "non_finite"),
        (5.0, MWD_STATUS_OK + 1, "tool_fault"),
    ],
)
def test_value_refusals_at_the_range_ends(value, status, reason):
    gate = _gate(bit_speed_min=-10.0, bit_speed_max=250.0)
    assert gate.value_refusal(value, status) == reason
    assert gate.usable_value(value, status) is (reason is None)


def test_the_future_and_age_limits_are_inclusive_to_the_nanosecond():
    gate = _gate(future_tolerance_s=0.05, mwd_max_bit_acceleration_rad_s2=0.0)
    arrival = 10 * S
    assert gate.refusal(arrival + 50 * MS, 1.0, arrival, MWD_STATUS_OK) is None
    assert gate.refusal(arrival + 50 * MS + 1, 1.0, arrival, MWD_STATUS_OK) == "future"
    assert gate.refusal(arrival - 2 * S, 1.0, arrival, MWD_STATUS_OK) is None  # the horizon
    assert gate.refusal(arrival - 2 * S - 1, 1.0, arrival, MWD_STATUS_OK) == "too_old"


def test_an_implausible_jump_is_one_beyond_the_acceleration_bound_plus_the_margin():
    gate = _gate(mwd_max_bit_acceleration_rad_s2=100.0)
    gate.accept(0, 0, 10.0)
    allowed = 100.0 * 0.01 + JUMP_MARGIN_RAD_S  # 10 ms later
    assert not gate.implausible_jump(10 * MS, 10.0 + allowed)
    assert not gate.implausible_jump(10 * MS, 10.0 - allowed)
    assert gate.implausible_jump(10 * MS, 10.0 + allowed + 1e-6)
    assert gate.implausible_jump(-10 * MS, 10.0 - allowed - 1e-6)  # an older sample too
    assert gate.refusal(10 * MS, 10.0 + allowed + 1e-6, 10 * MS, MWD_STATUS_OK) == (
        "implausible_jump"
    )


def test_a_small_acceleration_bound_still_checks_and_zero_turns_it_off():
    gate = _gate(mwd_max_bit_acceleration_rad_s2=0.5)
    gate.accept(0, 0, 10.0)
    assert gate.implausible_jump(S, 11.1)  # 0.5 rad/s in 1 s + 0.5 margin
    assert not gate.implausible_jump(S, 10.9)
    off = _gate(mwd_max_bit_acceleration_rad_s2=0.0)
    off.accept(0, 0, 10.0)
    assert not off.implausible_jump(1, 200.0)


def test_nothing_to_jump_from_before_the_first_sample():
    assert not _gate().implausible_jump(0, 200.0)


def test_stale_exactly_at_the_timeout_and_not_before():
    gate = _gate(stale_timeout_s=0.5)
    assert gate.stale(0)  # nothing accepted yet
    gate.accept(S, 0, 1.0)
    assert not gate.stale(S + 500 * MS)
    assert gate.stale(S + 500 * MS + 1)


def test_accept_and_reject_count_and_remember():
    gate = _gate()
    gate.accept(7 * S, 6 * S, 3.0)
    gate.accept(8 * S, 7 * S, 4.0)
    gate.reject("future")
    gate.reject("future")
    assert gate.accepted == 2
    assert gate.last_sample == (7 * S, 4.0)
    assert gate.last_accept_ns == 8 * S
    assert gate.rejected["future"] == 2
    assert sum(gate.rejected.values()) == 2


# --- sequence numbers --------------------------------------------------------------------


def test_a_number_is_remembered_for_the_window_to_the_nanosecond():
    check = SequenceCheck(256, repeat_window_s=0.25)
    assert check.refusal(5, 0) is None
    assert check.refusal(5, 250 * MS) == "repeated_sequence"  # at the window's edge
    fresh = SequenceCheck(256, repeat_window_s=0.25)
    fresh.refusal(5, 0)
    assert fresh.refusal(5, 250 * MS + 1) is None  # forgotten just past it


def test_the_window_forgets_by_arrival_time_not_by_sequence_number():
    check = SequenceCheck(256, repeat_window_s=0.25)
    check.refusal(200, 0)
    check.refusal(201, 300 * MS)  # 200 is past the window, whatever its number
    assert check.refusal(200, 310 * MS) is None
    assert check.reordered == 1


@pytest.mark.parametrize(("modulo", "half"), [(256, 128), (2**32, 2**31)])
def test_half_the_sequence_width_ahead_is_a_gap_beyond_it_a_reorder(modulo, half):
    check = SequenceCheck(modulo, repeat_window_s=0.001)
    check.refusal(0, 0)
    check.refusal(half, S)  # exactly half ahead: forward, half - 1 lost
    assert (check.gaps, check.reordered) == (half - 1, 0)
    check.refusal((half + half + 1) % modulo, 2 * S)  # half + 1 ahead (mod): behind
    assert check.reordered == 1
    check.refusal(half - 1, 3 * S)
    assert check.reordered == 2  # counted each time


def test_an_odd_width_splits_at_its_floor_half():
    check = SequenceCheck(255, repeat_window_s=0.001)
    check.refusal(0, 0)
    check.refusal(127, S)  # 127 = 255 // 2 ahead: forward
    assert check.reordered == 0
    check.refusal(127 + 128, 2 * S)  # 128 ahead: behind
    assert check.reordered == 1


def test_sequence_numbers_wrap_at_the_link_width():
    check = SequenceCheck(256, repeat_window_s=0.25)
    check.refusal(255, 0)
    assert check.refusal(256, MS) is None  # 0 on the wire
    assert check.refusal(0, 2 * MS) == "repeated_sequence"
    assert check.gaps == 0


# --- the rate limit ----------------------------------------------------------------------


def test_a_burst_of_one_seconds_worth_then_the_rate():
    bucket = RateLimit(200.0)
    burst = [bucket.allow(0) for _ in range(201)]
    assert burst.count(True) == 200 and burst[-1] is False
    assert bucket.allow(5 * MS)  # 5 ms: one sample's credit
    assert not bucket.allow(5 * MS)
    assert not bucket.allow(10 * MS - 1)
    assert bucket.allow(10 * MS)


def test_a_clock_that_steps_back_gives_no_credit():
    bucket = RateLimit(1.0)
    assert bucket.allow(10 * S)
    assert not bucket.allow(5 * S)
    assert not bucket.allow(5 * S + S // 2)  # credit counts from 5 s, not from 10 s
    assert bucket.allow(6 * S)


def test_a_rate_below_one_hertz_still_bursts_one():
    bucket = RateLimit(0.5)
    assert bucket.allow(0)
    assert not bucket.allow(S)
    assert bucket.allow(2 * S)


def test_a_very_high_rate_costs_at_least_a_nanosecond():
    bucket = RateLimit(4e9)
    allowed = sum(bucket.allow(0) for _ in range(10))
    assert allowed == 10  # the 1 s burst of a 1 ns cost holds 10 easily
    assert bucket.cost_ns == 1


# --- a stuck MWD ---------------------------------------------------------------------------


def _feed(signal: StuckSignal, start_ns: int, n: int, value: float, speeds, period_ns=5 * MS):
    for i in range(n):
        signal.observe(start_ns + i * period_ns, value, speeds(i), floor=0.1)
    return start_ns + n * period_ns


def test_stuck_after_the_time_and_the_count_with_the_surface_moving():
    signal = StuckSignal(after_s=0.5, min_samples=100)
    # 101 samples 5 ms apart: the 101st is 500 ms after the first, 100 repeats
    _feed(signal, 0, 100, 7.0, lambda i: 10.0 + 0.01 * i)
    assert StuckSignal(after_s=0.5, min_samples=1).stuck is False  # before any sample
    assert signal.stuck is False  # 495 ms, 99 repeats
    signal.observe(500 * MS, 7.0, 11.1, floor=0.1)
    assert signal.stuck is True


def test_not_stuck_while_the_surface_moves_no_more_than_half_a_rad_s():
    signal = StuckSignal(after_s=0.1, min_samples=5)
    _feed(signal, 0, 50, 7.0, lambda i: 10.0 + 0.5 * (i % 2))
    assert signal.stuck is False
    signal.observe(50 * 5 * MS, 7.0, 9.99, floor=0.1)  # now 0.51 apart
    assert signal.stuck is True


def test_a_new_value_or_a_stuck_bit_restarts_the_count():
    signal = StuckSignal(after_s=0.1, min_samples=5)
    t = _feed(signal, 0, 30, 7.0, lambda i: 10.0 + i)
    assert signal.stuck
    signal.observe(t, 7.5, 50.0, floor=0.1)
    assert signal.stuck is False
    t = _feed(signal, t + 5 * MS, 10, 7.5, lambda i: 50.0)  # surface still: not stuck
    assert not signal.stuck
    zero = StuckSignal(after_s=0.1, min_samples=5)
    _feed(zero, 0, 50, 0.1, lambda i: 10.0 + i)  # at the floor: a stuck bit reads 0
    assert not zero.stuck
    _feed(zero, 0, 50, -0.1, lambda i: 10.0 + i)
    assert not zero.stuck


def test_a_missing_surface_speed_neither_moves_nor_stops_the_watch():
    signal = StuckSignal(after_s=0.05, min_samples=3)
    signal.observe(0, 7.0, math.nan, floor=0.1)
    _feed(signal, 5 * MS, 20, 7.0, lambda i: math.nan)
    assert not signal.stuck  # no surface speed: nothing says the bit moves
    _feed(signal, 105 * MS, 2, 7.0, lambda i: 10.0 + 5.0 * i)
    assert signal.stuck  # the first two finite speeds bound the range


def test_the_count_must_reach_min_samples_exactly():
    signal = StuckSignal(after_s=0.0, min_samples=3)
    _feed(signal, 0, 3, 7.0, lambda i: 10.0 * i)  # first sample + 2 repeats
    assert not signal.stuck
    signal.observe(100 * MS, 7.0, 40.0, floor=0.1)  # third repeat
    assert signal.stuck


# --- the command limiter -------------------------------------------------------------------


def test_non_finite_targets_are_counted_one_each_and_the_command_stands():
    limiter = CommandLimiter(SafetySettings(max_acceleration=10.0), 20.0)
    assert limiter.non_finite_targets == 0
    assert limiter.limit(math.nan, 0.005) == 20.0
    assert limiter.limit(math.inf, 0.005) == 20.0
    assert limiter.non_finite_targets == 2


def test_an_unpublished_command_follows_a_committed_one_a_published_one_sticks():
    limiter = CommandLimiter(SafetySettings(), 20.0)
    assert limiter.published is False
    limiter.commit(21.0, published=False)  # before the first: the reference moves
    assert limiter.command == 21.0 and not limiter.published
    limiter.commit(22.0, published=True)
    assert limiter.command == 22.0 and limiter.published
    limiter.commit(30.0, published=False)  # a command not sent does not move the drive
    assert limiter.command == 22.0 and limiter.published


# --- who commands --------------------------------------------------------------------------


def _value(kind, reason=""):
    return DelayedValue(5.0, 0.0, kind, 4, reason)


def _engaged() -> FallbackPolicy:
    policy = FallbackPolicy(SafetySettings(stale_timeout_s=0.5), silent_until_heard=True)
    first = policy.decide(_value(INTERPOLATED), stale=False)
    assert first.engage is True and first.events == ["feedback engaged"]
    return policy


def test_feedback_engages_once_then_runs_interpolated_or_extrapolated():
    policy = FallbackPolicy(SafetySettings(), silent_until_heard=False)
    assert (policy.engaged, policy.fell_back, policy.latched) == (False, False, "")
    first = policy.decide(_value(EXTRAPOLATED), stale=False)
    assert (first.source, first.engage) == (CommandSource.EXTRAPOLATED, True)
    again = policy.decide(_value(INTERPOLATED), stale=False)
    assert (again.source, again.engage, again.events) == (CommandSource.FEEDBACK, False, [])
    assert again.feedback and first.feedback


def test_an_extrapolation_on_stale_data_is_not_feedback():
    policy = _engaged()
    decision = policy.decide(_value(EXTRAPOLATED), stale=True)
    assert decision.source == CommandSource.FALLBACK
    assert decision.fell_back == "stale data, nothing accepted for 0.5 s"


def test_a_gap_holds_only_while_samples_arrive():
    policy = _engaged()
    assert policy.decide(_value(UNAVAILABLE, GAP), stale=False).source == CommandSource.HOLD
    lost = policy.decide(_value(UNAVAILABLE, GAP), stale=True)
    assert lost.source == CommandSource.FALLBACK
    assert lost.fell_back == "stale data, nothing accepted for 0.5 s"


@pytest.mark.parametrize(
    ("reason", "said"),
    [
        (SURFACE_SILENT, "no surface sample for 0.5 s"),
        (IMPLAUSIBLE, "the surface observer's bit speed is implausible"),
        (MWD_STUCK, "the MWD repeats one value while the surface moves (tool stuck)"),
        (MWD_IMPLAUSIBLE, "the MWD contradicts the surface signals (forged or faulty samples)"),
        (MWD_JUMPS, "the MWD jumps faster than a bit can turn (forged or faulty samples)"),
        (LATE, "no sample after t - tau (link silent, or latency above tau)"),
    ],
)
def test_each_loss_of_feedback_says_why(reason, said):
    policy = _engaged()
    lost = policy.decide(_value(UNAVAILABLE, reason), stale=False)
    assert (lost.source, lost.fell_back) == (CommandSource.FALLBACK, said)
    assert (policy.engaged, policy.fell_back) == (False, True)
    after = policy.decide(_value(UNAVAILABLE, reason), stale=False)
    assert (after.source, after.fell_back) == (CommandSource.FALLBACK, "")  # said once
    back = policy.decide(_value(INTERPOLATED), stale=False)
    assert back.engage and back.events == ["feedback recovered"]


def test_before_feedback_engages_the_controller_is_starting_up():
    policy = FallbackPolicy(SafetySettings(), silent_until_heard=True)
    decision = policy.decide(_value(UNAVAILABLE, GAP), stale=True)
    assert (decision.source, decision.fell_back) == (CommandSource.STARTUP, "")
    assert not policy.publishes(CommandSource.STARTUP, top_drive_heard=False)
    assert policy.publishes(CommandSource.STARTUP, top_drive_heard=True)
    assert policy.publishes(CommandSource.FALLBACK, top_drive_heard=False)
    lockstep = FallbackPolicy(SafetySettings(), silent_until_heard=False)
    assert lockstep.publishes(CommandSource.STARTUP, top_drive_heard=False)


def test_a_latched_fault_keeps_the_fallback_whatever_comes():
    policy = _engaged()
    lost = policy.lose_feedback("non-finite target", latch=True)
    assert (lost.source, lost.fell_back, policy.latched) == (
        CommandSource.FALLBACK,
        "non-finite target",
        "non-finite target",
    )
    assert (policy.engaged, policy.fell_back) == (False, True)
    for _ in range(3):
        decision = policy.decide(_value(INTERPOLATED), stale=False)
        assert (decision.source, decision.engage) == (CommandSource.FALLBACK, False)
    unlatched = _engaged()
    unlatched.lose_feedback("a reason")
    assert unlatched.latched == ""
    assert unlatched.decide(_value(INTERPOLATED), stale=False).engage


def test_stuck_exactly_after_s_after_the_first_repeat_to_the_nanosecond():
    signal = StuckSignal(after_s=2.0, min_samples=1)
    signal.observe(0, 7.0, 10.0, floor=0.1)
    signal.observe(2 * S - 1, 7.0, 11.0, floor=0.1)
    assert signal.stuck is False
    signal.observe(2 * S, 7.0, 11.0, floor=0.1)
    assert signal.stuck is True


# --- the jump flood ------------------------------------------------------------------------


def test_a_flood_is_twenty_jumps_within_one_second_to_the_nanosecond():
    flood = JumpFlood()
    for k in range(JUMP_FLOOD_COUNT):
        flood.add(k * 10 * MS)
    first = 0
    assert flood.flooded(first + S)  # the window's edge is in
    assert not flood.flooded(first + S + 1)
    for k in range(JUMP_FLOOD_COUNT, 3 * JUMP_FLOOD_COUNT):  # more of them: still a flood
        flood.add(k * 10 * MS)
    assert flood.flooded(3 * JUMP_FLOOD_COUNT * 10 * MS)


def test_nineteen_recent_jumps_and_an_old_one_are_no_flood():
    flood = JumpFlood()
    flood.add(0)
    for k in range(JUMP_FLOOD_COUNT - 1):
        flood.add(600 * MS + k * MS)
    assert not flood.flooded(1_100 * MS)  # the oldest of the twenty is 1.1 s back
    assert not JumpFlood().flooded(0)


def test_the_default_repeat_window_is_a_quarter_second():
    check = SequenceCheck(256)
    check.refusal(9, 0)
    assert check.refusal(9, 250 * MS) == "repeated_sequence"
    assert check.refusal(9, 500 * MS + 1) is None


@pytest.mark.parametrize(
    ("values", "message"),
    [
        (
            {"max_speed": 120.0, "drive_rating_rad_s": 100.0},
            "safety.max_speed: must not exceed drive_rating_rad_s = 100 rad/s, got 120.0",
        ),
        (
            {"fallback_speed": 101.0, "drive_rating_rad_s": 100.0, "max_speed": 100.0},
            "safety.fallback_speed: must not exceed drive_rating_rad_s = 100 rad/s, got 101.0",
        ),
        ({"min_speed": 5.0, "max_speed": 5.0}, "safety.min_speed: must be below max_speed"),
        (
            {"bit_speed_min": 3.0, "bit_speed_max": 3.0},
            "safety.bit_speed_min: must be below bit_speed_max",
        ),
    ],
)
def test_limits_out_of_order_are_refused_in_one_line_naming_the_key(values, message):
    with pytest.raises(SettingsError) as refused:
        SafetySettings(**values)
    assert str(refused.value) == message


def test_limits_at_the_drive_rating_are_accepted():
    rating = 100.0
    held = SafetySettings(drive_rating_rad_s=rating, max_speed=rating, fallback_speed=rating)
    assert held.max_speed == held.fallback_speed == rating
