"""The tool-clock estimator against exchanges built by hand with a known clock."""

from __future__ import annotations

import random

import pytest

from controller.clock_sync import ClockSyncSettings, ToolClock
from rigkit.settings import SettingsError

S = 1_000_000_000
MS = 1_000_000


def _exchange(clock, now_ns, offset_ns, down_ns, up_ns):
    """Send the due probe at ``now_ns``; the tool stamps it on arrival (its clock: the
    controller's plus ``offset_ns``); the reply arrives ``up_ns`` later."""
    probe = clock.due_probe(now_ns)
    if probe is None:
        return []
    arrival_downhole = probe.t_ns + down_ns
    return clock.on_reply(arrival_downhole + offset_ns, probe.probe_id, arrival_downhole + up_ns)


def _run(
    clock, seconds, offset, drift_ppm=0.0, down=30 * MS, up=30 * MS, jitter=0, seed=1, start=0.0
):
    rng = random.Random(seed)
    events = []
    for k in range(int(start * 100), int((start + seconds) * 100)):
        now = k * 10 * MS
        off = offset(now) if callable(offset) else offset
        off += round(drift_ppm * 1e-6 * now)
        events += _exchange(clock, now, off, down, up + rng.randint(0, jitter))
    return events


def test_symmetric_latency_gives_the_offset_and_a_report():
    clock = ToolClock(ClockSyncSettings())
    events = _run(clock, 5.0, 1.234 * S)
    assert clock.reliable
    assert clock.offset_at(5 * S) == pytest.approx(1.234 * S, abs=1e3)  # 1 us
    assert any(e.startswith("tool clock: offset +1234.0 ms") for e in events)
    assert clock.to_controller(10 * S, 5 * S) == pytest.approx(10 * S - 1.234 * S, abs=1e3)


def test_an_asymmetric_link_biases_by_half_the_asymmetry():
    clock = ToolClock(ClockSyncSettings())
    _run(clock, 5.0, 0, down=10 * MS, up=50 * MS)
    # t2 - (t1 + t4) / 2 = offset + (down - up) / 2: the residual of the method
    assert clock.offset_at(5 * S) == pytest.approx(-20 * MS, abs=1e3)


def test_a_drift_is_fitted_once_the_probes_span_30_seconds():
    clock = ToolClock(ClockSyncSettings())
    _run(clock, 20.0, 0.5 * S, drift_ppm=100.0)
    assert clock.drift_ppm == 0.0  # 20 s is too short to fit a drift
    clock = ToolClock(ClockSyncSettings())
    _run(clock, 120.0, 0.5 * S, drift_ppm=100.0)
    assert clock.drift_ppm == pytest.approx(100.0, abs=0.5)
    assert clock.offset_at(120 * S) == pytest.approx(0.5 * S + 12 * MS, abs=0.1 * MS)


def test_a_step_is_an_event_once_confirmed_and_then_followed():
    clock = ToolClock(ClockSyncSettings())
    events = _run(clock, 40.0, lambda now: 0 if now < 30 * S else 300 * MS)
    steps = [e for e in events if "stepped" in e]
    assert steps == ["tool clock stepped by +300.0 ms"]
    assert clock.offset_at(40 * S) == pytest.approx(300 * MS, abs=1e3)


def test_a_single_wild_reply_is_not_a_step_and_does_not_move_the_estimate():
    clock = ToolClock(ClockSyncSettings())
    events = _run(clock, 31.0, lambda now: 200 * MS if 20 * S <= now < 20.01 * S else 0)
    assert not any("stepped" in e for e in events)
    assert clock.offset_at(31 * S) == pytest.approx(0, abs=1e3)


def test_queued_replies_are_left_out():
    clock = ToolClock(ClockSyncSettings())
    for k in range(60):  # every third reply waits 40 ms in a queue on the way up
        now = k * 100 * MS
        up = 30 * MS + (40 * MS if k % 3 == 0 else 0)
        _exchange(clock, now, 7 * MS, 30 * MS, up)
    assert clock.offset_at(6 * S) == pytest.approx(7 * MS, abs=1e3)


def test_slow_first_replies_are_dropped_once_quicker_ones_come():
    """A link still warming up (the first replies queued 300 ms on the way down) must not
    delay the estimate: once the round trip is short, those replies leave the fit."""
    clock = ToolClock(ClockSyncSettings())
    now, events = 0, []
    for _ in range(3):
        events += _exchange(clock, now, 5 * MS, 330 * MS, 30 * MS)
        now += 100 * MS
    assert clock.reliable  # three consistent (if biased) replies
    for _ in range(3):
        events += _exchange(clock, now, 5 * MS, 30 * MS, 30 * MS)
        now += 100 * MS
    assert clock.reliable
    assert not any("stepped" in e for e in events)
    assert clock.offset_at(now) == pytest.approx(5 * MS, abs=1e3)


def test_probes_stay_fast_until_the_estimate_is_reliable():
    clock = ToolClock(ClockSyncSettings(probe_interval_s=1.0))
    sent = [k * 100 * MS for k in range(40) if clock.due_probe(k * 100 * MS) is not None]
    assert len(sent) == 40  # nothing answered: every 0.1 s, past the ten first probes
    clock = ToolClock(ClockSyncSettings(probe_interval_s=1.0))
    _run(clock, 4.0, 0)
    assert clock.reliable and clock.probes_sent == 10 + 3  # then 1 Hz


def test_until_three_consistent_replies_nothing_is_placed():
    clock = ToolClock(ClockSyncSettings())
    assert clock.to_controller(5 * S, 0) is None
    _exchange(clock, 0, 0, 30 * MS, 30 * MS)
    _exchange(clock, 200 * MS, 0, 30 * MS, 30 * MS)
    assert not clock.reliable and clock.to_controller(5 * S, 0) is None


def test_a_scattered_link_stays_unreliable_until_enough_replies_average_it():
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=1.0))
    _run(clock, 0.35, 0, jitter=60 * MS)  # four replies with 60 ms of uplink jitter
    assert not clock.reliable
    _run(clock, 60.0, 0, jitter=60 * MS, start=0.35)
    assert clock.reliable
    # every reply is late by half its jitter on average: -15 ms, within the 2 ms error
    assert clock.offset_at(60 * S) == pytest.approx(-15 * MS, abs=3 * MS)


def test_a_link_that_never_answers_is_placed_one_way():
    clock = ToolClock(ClockSyncSettings(link_latency_s=0.05), start_ns=0)
    events = []
    for k in range(500):  # samples taken at t, stamped t + 2 s, arriving 50-60 ms later
        taken = k * 10 * MS
        events += clock.on_sample(taken + 2 * S, taken + 50 * MS + (k % 3) * 5 * MS)
    assert clock.method == "one_way" and clock.reliable
    assert clock.offset_at(5 * S) == pytest.approx(2 * S, abs=1e3)
    assert sum("one-way" in e for e in events) == 1
    forged = ToolClock(ClockSyncSettings(), start_ns=0)
    forged.on_sample(2**62, 4 * S)  # a corrupted stamp 146 years off is ignored
    assert forged.offset_at(4 * S) is None


def test_replies_after_a_one_way_start_begin_their_own_estimate_and_are_no_step():
    """A loaded start-up: no reply for 4 s, the samples arriving in a backlog 300 ms late
    (the one-way offset looks reliable and is 300 ms off); then the replies come."""
    clock = ToolClock(ClockSyncSettings(), start_ns=0)
    for k in range(400):
        taken = k * 10 * MS
        clock.on_sample(taken + 2 * S, taken + 300 * MS + (k % 2) * MS)
    assert clock.method == "one_way" and clock.reliable
    assert clock.offset_at(4 * S) == pytest.approx(2 * S - 280 * MS, abs=2 * MS)
    events = _run(clock, 10.0, 2 * S, start=4.0)
    assert clock.method == "two_way" and clock.steps == 0
    assert not any("stepped" in str(e) for e in events)
    assert clock.reliable and clock.offset_at(14 * S) == pytest.approx(2 * S, abs=1 * MS)


def test_none_trusts_the_tool():
    clock = ToolClock(ClockSyncSettings(method="none"))
    assert clock.reliable and clock.to_controller(123, 0) == 123 and clock.due_probe(0) is None


@pytest.mark.parametrize(
    ("key", "value"), [("method", "ntp"), ("tolerance_s", 0.0), ("probe_interval_s", 0.0)]
)
def test_bad_clock_settings_name_the_key(key, value):
    with pytest.raises(SettingsError, match=rf"clock\.{key}"):
        ClockSyncSettings(**{key: value})
