"""The tool-clock estimator's rules at their edges, from exchanges built by hand: the
settings' ranges, the report and its units, probe pacing, reply matching, the round-trip
slack, the step rule, the outlier rule, the drift span and the one-way fallback."""

from __future__ import annotations

import itertools

import pytest

from controller.clock_sync import ClockSyncSettings, ToolClock
from rigkit.events import EventKind, kind_of
from rigkit.settings import SettingsError

S = 1_000_000_000
MS = 1_000_000


def _reply(clock: ToolClock, now_ns: int, offset_ns: int, down_ns: int, up_ns: int):
    """The due probe at ``now_ns``, stamped by the tool on arrival, answered ``up_ns`` later
    (None when no probe is due)."""
    probe = clock.due_probe(now_ns)
    if probe is None:
        return None
    downhole = probe.t_ns + down_ns
    return clock.on_reply(downhole + offset_ns, probe.probe_id, downhole + up_ns)


def _settle(clock: ToolClock, offset_ns: int, until_s: float, rtt_ns: int = 4 * MS, t0_s=0.0):
    events = []
    for k in range(int(t0_s * 1000), int(until_s * 1000)):  # every ms; probes when due
        got = _reply(clock, k * MS, offset_ns, rtt_ns // 2, rtt_ns // 2)
        events += got or []
    return events


# --- settings ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "good", "bad"),
    [
        ("probe_interval_s", (0.01, 60.0), (0.0099, 60.01)),
        ("window", (3, 1000), (2, 1001)),
        ("rtt_slack_s", (0.0, 10.0), (-0.001, 10.01)),
        ("tolerance_s", (1e-9, 1.0), (0.0, 1.01)),
        ("step_s", (1e-9, 3600.0), (0.0, 3600.1)),
        ("one_way_after_s", (1e-9, 3600.0), (0.0, 3600.1)),
        ("link_latency_s", (0.0, 60.0), (-0.001, 60.1)),
        ("max_pending", (1, 10_000_000), (0, 10_000_001)),
    ],
)
def test_each_clock_setting_accepts_its_range_and_names_itself_outside(key, good, bad):
    for value in good:
        assert getattr(ClockSyncSettings(**{key: value}), key) == value
    for value in bad:
        with pytest.raises(SettingsError, match=rf"^clock\.{key}: "):
            ClockSyncSettings(**{key: value})


def test_the_method_is_one_of_three():
    for method in ("two_way", "one_way", "none"):
        assert ClockSyncSettings(method=method).method == method
    with pytest.raises(SettingsError, match=r"clock\.method: one of .*'ntp'"):
        ClockSyncSettings(method="ntp")


# --- probes and replies ---------------------------------------------------------------------


def test_probes_come_ten_times_faster_for_the_first_ten_and_while_unreliable():
    clock = ToolClock(ClockSyncSettings(probe_interval_s=1.0), start_ns=5 * S)
    assert clock.due_probe(5 * S - 1) is None  # not before the start
    sent = []
    for k in range(40_000):  # 40 s, every ms; the tool never answers
        probe = clock.due_probe(5 * S + k * MS)
        if probe is not None:
            sent.append(probe)
    times = [p.t_ns for p in sent]
    assert all(b - a == 100 * MS for a, b in itertools.pairwise(times))  # unreliable
    assert [p.probe_id for p in sent[:3]] == [0, 1, 2]
    assert sent[256].probe_id == 0  # the DBC's 8-bit ProbeId wraps
    assert clock.summary(0)["probes_sent"] == len(sent) == 400


def test_reliable_after_ten_probes_the_interval_is_the_configured_one():
    clock = ToolClock(ClockSyncSettings(probe_interval_s=1.0))
    _settle(clock, 250 * MS, 5.0)
    assert clock.reliable
    times = []
    for k in range(5_000, 9_000):
        now = k * MS
        if _reply(clock, now, 250 * MS, 2 * MS, 2 * MS) is not None:
            times.append(now)
    assert [b - a for a, b in itertools.pairwise(times)] == [S] * (len(times) - 1)


def test_replies_that_match_no_probe_are_counted_and_ignored():
    clock = ToolClock(ClockSyncSettings())
    probe = clock.due_probe(10 * S)
    assert clock.on_reply(11 * S, probe.probe_id + 1, 10 * S + 4 * MS) == []  # unknown id
    assert clock.on_reply(11 * S, probe.probe_id, 10 * S - 1) == []  # before it was sent
    assert clock.summary(10 * S)["replies_unmatched"] == 2
    again = clock.due_probe(10 * S + 100 * MS)
    clock.on_reply(11 * S, again.probe_id + 256, 10 * S + 104 * MS)  # the id, mod 256
    assert clock.summary(10 * S)["replies"] == 1
    assert clock.on_reply(11 * S, again.probe_id, 10 * S + 105 * MS) == []  # answered already
    assert clock.summary(10 * S)["replies_unmatched"] == 3


def test_the_round_trip_slack_is_inclusive():
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.003))
    for k, rtt in enumerate((4 * MS, 4 * MS, 4 * MS, 7 * MS, 7 * MS + 2)):
        probe = clock.due_probe(k * 100 * MS)
        sent = probe.t_ns
        clock.on_reply(sent + rtt // 2 + 250 * MS, probe.probe_id, sent + rtt)
    # the 7 ms reply is kept (4 + 3 ms), the 7 ms + 2 ns one is not
    assert clock.summary(0)["min_rtt_ms"] == 4.0
    assert len(clock._points) == 4


def test_a_one_way_estimate_gives_way_to_the_first_reply():
    clock = ToolClock(ClockSyncSettings(one_way_after_s=1.0), start_ns=0)
    for k in range(200):
        clock.on_sample(k * 10 * MS + 2 * S, k * 10 * MS + 30 * MS)
    assert clock.method == "one_way"
    probe = clock.due_probe(2 * S)
    clock.on_reply(2 * S + 2 * MS + 1_990 * MS, probe.probe_id, 2 * S + 4 * MS)
    assert clock.method == "two_way"
    assert clock.on_sample(3 * S, 3 * S) == []  # samples no longer place the clock


def _stamped(clock, start_ns, seconds, offset_ns, latency_ns, every_ns=10 * MS):
    """MWD samples every ``every_ns`` from ``start_ns``, the tool ``offset_ns`` ahead, each
    ``latency_ns`` late."""
    for t in range(start_ns, start_ns + round(seconds * S), every_ns):
        clock.on_sample(t + offset_ns, t + latency_ns)


def test_a_reply_that_puts_the_samples_in_the_future_is_refused_and_the_tool_heard():
    """A forger alone on the probe, 255 ms behind the tool: its reply would put the MWD's
    samples (30 ms late) 225 ms in the future.  Refused and said; the probe still waits
    for the tool's own answer, which is taken."""
    clock = ToolClock(ClockSyncSettings(), start_ns=0)
    _stamped(clock, 0, 2.0, 0, 30 * MS)
    probe = clock.due_probe(2 * S)
    arrival = 2 * S + 6 * MS
    (said,) = clock.on_reply(2 * S + 3 * MS - 255 * MS, probe.probe_id, arrival)
    assert said == (
        f"tool clock: a reply to probe {probe.probe_id} would put the MWD's samples 225.0 ms "
        "in the future: a forged reply (or the tool's clock stepped back), not used (1 so far)"
    )
    assert kind_of(said) == EventKind.CLOCK
    assert clock.replies == 0 and clock.summary(arrival)["replies_acausal"] == 1
    assert clock.on_reply(2 * S + 3 * MS, probe.probe_id, arrival + MS) == []  # the tool's
    assert clock.replies == 1 and clock.offset_at(arrival) == pytest.approx(0.0, abs=2 * MS)


def test_a_reply_within_the_margin_of_the_samples_floor_is_taken():
    clock = ToolClock(ClockSyncSettings(causal_margin_s=0.02), start_ns=0)
    _stamped(clock, 0, 2.0, 0, 0)  # no latency: the floor is the offset itself
    probe = clock.due_probe(2 * S)
    assert clock.on_reply(2 * S + 2 * MS - 19 * MS, probe.probe_id, 2 * S + 4 * MS) == []
    assert clock.replies == 1 and clock.replies_acausal == 0


def test_a_tenth_of_forged_future_stamps_does_not_lift_the_floor():
    """Forged samples stamped an hour ahead, one in twelve: the floor is the genuine
    samples', and the tool's reply is taken."""
    clock = ToolClock(ClockSyncSettings(), start_ns=0)
    for k, t in enumerate(range(0, 2 * S, 10 * MS)):
        forged = k % 12 == 0
        clock.on_sample(t + (1_000 * S if forged else 0), t + 30 * MS)
    probe = clock.due_probe(2 * S)
    assert clock.on_reply(2 * S + 2 * MS, probe.probe_id, 2 * S + 4 * MS) == []
    assert clock.replies == 1 and clock.replies_acausal == 0


def test_a_reply_is_held_against_the_samples_ninetieth_percentile():
    """Ten samples 0 to 90 ms late: the floor is the least delayed one's (the 90th
    percentile of ten is the largest t_tool - arrival), and a reply 50 ms behind it is
    refused as 50 ms ahead; two such replies are counted as two."""
    clock = ToolClock(ClockSyncSettings(causal_margin_s=0.02), start_ns=0)
    for k in range(10):
        clock.on_sample(k * 100 * MS, k * 100 * MS + (9 - k) * 10 * MS)
    said, probes = [], []
    for t in (S, S + 200 * MS):
        probes.append(clock.due_probe(t).probe_id)
        said += clock.on_reply(t + 2 * MS - 50 * MS, probes[-1], t + 4 * MS)
    assert said[0].startswith(f"tool clock: a reply to probe {probes[0]} would put")
    assert "samples 50.0 ms in the future" in said[0]
    assert clock.replies_acausal == 2 and clock.replies == 0


@pytest.mark.parametrize(
    ("margin_s", "behind_ns", "refused"),
    [
        (0.02, 20 * MS, False),  # exactly the margin ahead: taken
        (1.0, S + 1, True),  # a nanosecond beyond a margin of a second: refused
    ],
)
def test_the_causal_margin_is_the_last_offset_taken(margin_s, behind_ns, refused):
    clock = ToolClock(ClockSyncSettings(causal_margin_s=margin_s, rtt_slack_s=10.0), start_ns=0)
    _stamped(clock, 0, 2.0, 0, 0)
    probe = clock.due_probe(2 * S)
    clock.on_reply(2 * S + 2 * MS - behind_ns, probe.probe_id, 2 * S + 4 * MS)
    assert clock.replies_acausal == int(refused) and clock.replies == int(not refused)


def test_a_sample_exactly_two_seconds_old_still_holds_a_reply():
    clock = ToolClock(ClockSyncSettings(), start_ns=0)
    clock.on_sample(500 * MS, 0)  # the tool 0.5 s ahead, exactly 2 s before the next
    clock.on_sample(2 * S, 2 * S)
    probe = clock.due_probe(2 * S)
    clock.on_reply(2 * S + 2 * MS, probe.probe_id, 2 * S + 4 * MS)  # the tool on time
    assert clock.replies_acausal == 1  # the sample at 0 s still counts: 0.5 s in the future


def test_only_the_last_two_seconds_of_samples_hold_a_reply():
    clock = ToolClock(ClockSyncSettings(), start_ns=0)
    _stamped(clock, 0, 1.0, 500 * MS, 30 * MS)  # the tool 0.5 s ahead, then stepped back
    _stamped(clock, 3 * S, 0.5, 0, 30 * MS)
    probe = clock.due_probe(3_500 * MS)
    assert clock.on_reply(3_502 * MS, probe.probe_id, 3_504 * MS) == []
    assert clock.replies == 1


# --- the report -------------------------------------------------------------------------------


def test_the_summary_in_its_units():
    clock = ToolClock(ClockSyncSettings())
    _settle(clock, 250 * MS, 3.0, rtt_ns=6 * MS)
    summary = clock.summary(3 * S)
    assert summary == {
        "method": "two_way",
        "reliable": True,
        "offset_estimate_s": pytest.approx(0.25, abs=1e-9),
        "drift_ppm": 0.0,
        "scatter_ms": pytest.approx(0.0, abs=1e-9),
        "probes_sent": summary["probes_sent"],
        "replies": summary["probes_sent"],
        "replies_unmatched": 0,
        "replies_conflicting": 0,
        "min_rtt_ms": 6.0,
        "one_way_spacing_ms": None,
        "replies_acausal": 0,
        "steps": 0,
    }
    assert summary["probes_sent"] == 12  # ten at 10 Hz (0 to 0.9 s), then 1 Hz: 1 s, 2 s
    fresh = ToolClock(ClockSyncSettings()).summary(0)
    assert fresh["offset_estimate_s"] is None and fresh["min_rtt_ms"] is None
    assert fresh["reliable"] is False and fresh["method"] == "two_way"
    assert fresh["scatter_ms"] == 0.0


def test_the_reliable_report_and_the_unreliable_one_say_their_numbers():
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002, window=3))
    events = _settle(clock, -1_500 * MS, 1.0)
    assert events == ["tool clock: offset -1500.0 ms, drift +0.0 ppm (3 probes, scatter 0.00 ms)"]
    assert kind_of(events[0]) == EventKind.CLOCK
    said: list[str] = []
    for k, wobble in enumerate((20, -20, 20, -20)):  # replies scattered by +-20 ms
        said = _one(clock, 2 * S + k * 100 * MS, -1_500 * MS + wobble * MS)
        if said:
            break
    (unreliable,) = said
    assert kind_of(unreliable) == EventKind.CLOCK
    prefix = "tool clock estimate unreliable: scatter "
    assert unreliable.startswith(prefix) and unreliable.endswith(" ms")
    scatter_ms = float(unreliable[len(prefix) : -3])
    # unreliable: the standard error scatter / sqrt(3) is above the 2 ms tolerance
    assert scatter_ms / 3**0.5 > 2.0
    assert clock.summary(3 * S)["scatter_ms"] == pytest.approx(scatter_ms, abs=0.05)


# --- steps and outliers ----------------------------------------------------------------------


def _steady_clock(offset_ns=0) -> ToolClock:
    clock = ToolClock(ClockSyncSettings(step_s=0.05, probe_interval_s=0.1))
    _settle(clock, offset_ns, 3.0)
    assert clock.reliable
    return clock


def _one(clock: ToolClock, now_ns: int, offset_ns: int) -> list[str]:
    clock._next_probe_ns = now_ns  # send now, whatever the pacing
    return _reply(clock, now_ns, offset_ns, 2 * MS, 2 * MS) or []


def test_a_jump_of_exactly_the_step_threshold_is_not_a_step():
    clock = _steady_clock()
    assert _one(clock, 4 * S, 50 * MS) == []
    assert _one(clock, 4 * S + 100 * MS, 50 * MS) == []
    assert clock.steps == 0


def test_a_step_beyond_the_threshold_is_an_event_once_confirmed():
    clock = _steady_clock()
    assert _one(clock, 4 * S, 100 * MS) == []  # suspect: one reply says nothing yet
    assert clock.offset_at(4 * S) == pytest.approx(0.0, abs=1e3)
    stepped = _one(clock, 4 * S + 100 * MS, 100 * MS)
    assert stepped == ["tool clock stepped by +100.0 ms"]
    assert kind_of(stepped[0]) == EventKind.CLOCK  # filed under controller/events/clock
    assert clock.steps == 1 and clock.summary(4 * S)["reliable"] is False
    assert clock.reliable is False  # not merely falsy: the status publishes it
    _one(clock, 4 * S + 200 * MS, 100 * MS)
    assert clock.reliable and clock.offset_at(5 * S) == pytest.approx(100 * MS, abs=1e3)
    assert clock.summary(5 * S)["steps"] == 1
    _one(clock, 6 * S, 300 * MS)
    assert _one(clock, 6 * S + 100 * MS, 300 * MS) == ["tool clock stepped by +200.0 ms"]
    assert clock.summary(7 * S)["steps"] == 2


def test_a_second_wild_reply_unlike_the_first_is_a_new_suspect_not_a_step():
    clock = _steady_clock()
    _one(clock, 4 * S, 100 * MS)
    # 100 ms off the line, 49 ms from the first: within half the jump, a step
    # 300 ms off, 200 ms from the first: more than half of 300, not the same step
    assert _one(clock, 4 * S + 100 * MS, 300 * MS) == []
    assert clock.steps == 0
    assert _one(clock, 4 * S + 200 * MS, 300 * MS) == ["tool clock stepped by +300.0 ms"]


def test_a_reply_far_off_the_line_is_dropped_by_the_fit():
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002, step_s=1.0, window=9))
    replies = [0, 0, 0, 0, 0, 0, 80 * MS]  # the last one 80 ms off, before any step rule
    for k, off in enumerate(replies):
        _one(clock, k * 100 * MS, off)
    clock_points = [p.offset_ns for p in clock._points]
    assert 80 * MS not in clock_points  # more than 4 robust sigmas and the tolerance off
    assert clock.offset_at(S) == pytest.approx(0.0, abs=1e3)
    for k in range(7, 20):
        _one(clock, k * 100 * MS, 0)
    assert len(clock._points) == 9  # the window still holds after the drop


def test_replies_within_the_tolerance_are_kept_however_tight_the_rest():
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002))
    for k, off in enumerate([0, 0, 0, 0, 0, 2 * MS]):
        _one(clock, k * 100 * MS, off)
    assert 2 * MS in [p.offset_ns for p in clock._points]  # the tolerance floors the limit


# --- the drift -------------------------------------------------------------------------------


def _spaced(clock: ToolClock, n: int, span_s: float, drift_ppm: float):
    for k in range(n):
        now = round(k * span_s / (n - 1) * S)
        _one(clock, now, round(drift_ppm * 1e-6 * now))


def test_a_drift_needs_five_replies_spanning_thirty_seconds():
    for n, span, fitted in ((5, 30.0, True), (4, 40.0, False), (5, 29.9, False)):
        clock = ToolClock(ClockSyncSettings(tolerance_s=0.1, step_s=1.0))
        _spaced(clock, n, span, 100.0)
        assert (clock.drift_ppm == pytest.approx(100.0, rel=1e-3)) is fitted, (n, span)
        if not fitted:
            assert clock.drift_ppm == 0.0


def test_a_fitted_drift_carries_the_offset_forward():
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.1, step_s=1.0))
    _spaced(clock, 7, 60.0, -50.0)
    assert clock.offset_at(120 * S) == pytest.approx(-50e-6 * 120 * S, rel=1e-3)
    assert clock.summary(120 * S)["drift_ppm"] == pytest.approx(-50.0, rel=1e-3)
    assert clock.summary(120 * S)["scatter_ms"] < 1e-3  # the points lie on the fitted line


# --- one way ---------------------------------------------------------------------------------


def test_one_way_waits_for_the_reply_time_then_places_the_clock_once():
    clock = ToolClock(ClockSyncSettings(one_way_after_s=3.0, link_latency_s=0.02), start_ns=0)
    assert clock.on_sample(2_000 * MS, 2_999 * MS) == []  # 2.999 s: still waiting
    (said,) = clock.on_sample(2_001 * MS, 3 * S)  # the tool 999 ms behind, as before
    assert said == "tool clock: no clock reply, one-way offset -979.0 ms " + (
        "(assumes a link latency of 20 ms)"
    )
    assert clock.offset_at(3 * S) == pytest.approx(-979 * MS, abs=1)
    assert clock.on_sample(4 * S, 5 * S + 100 * MS) == []  # said once
    assert clock.summary(4 * S)["method"] == "one_way"
    assert clock.reliable and clock.summary(4 * S)["one_way_spacing_ms"] == 0.0


def test_a_one_way_estimate_whose_floor_is_not_seen_is_placed_but_not_reliable():
    """Mud pulse: a value every 6 s, 3-20 s late.  The least delayed samples of the minute
    lie seconds apart, so the floor of the link's delay is not seen: the offset is placed
    (fused sensing may use it) and said to be unreliable, with the reason."""
    clock = ToolClock(ClockSyncSettings(method="one_way", link_latency_s=3.0), start_ns=0)
    latencies = (12.0, 5.5, 17.0, 9.0, 14.0, 6.8, 19.0, 11.0, 8.0, 15.0)
    said = []
    for k, latency in enumerate(latencies):
        taken = 6 * k * S
        said += clock.on_sample(taken, taken + round(latency * S))
    assert said == [
        "tool clock: no clock reply, one-way offset -9000.0 ms (assumes a link latency of "
        "3000 ms), not reliable until a second sample shows the floor of the link's delay"
    ]
    assert clock.placed and not clock.reliable
    summary = clock.summary(60 * S)
    assert summary["reliable"] is False and summary["method"] == "one_way"
    assert summary["one_way_spacing_ms"] == pytest.approx(1_300.0)  # 5.5 s and 6.8 s
    assert summary["offset_estimate_s"] == pytest.approx(-2.5)  # the truth is 0
    assert clock.to_controller(10 * S, 60 * S) is None
    assert clock.to_controller(10 * S, 60 * S, rough=True) == 12_500 * MS


@pytest.mark.parametrize(("apart_ns", "reliable"), [(S, True), (S + 1, False)])
def test_a_one_way_floor_is_seen_up_to_the_tolerance_itself(apart_ns, reliable):
    clock = ToolClock(ClockSyncSettings(method="one_way", one_way_tolerance_s=1.0), start_ns=0)
    clock.on_sample(0, 3 * S)
    clock.on_sample(6 * S, 9 * S + apart_ns)
    assert clock.reliable is reliable
    assert clock.summary(10 * S)["one_way_spacing_ms"] == apart_ns * 1e-6


def test_a_one_way_floor_seen_makes_the_estimate_reliable_and_says_so():
    clock = ToolClock(ClockSyncSettings(method="one_way", link_latency_s=0.0), start_ns=0)
    clock.on_sample(0, 5 * S)
    clock.on_sample(6 * S, 9 * S)  # 3 s late
    assert not clock.reliable
    (said,) = clock.on_sample(12 * S, 15 * S + 40 * MS)  # 3.04 s: the floor, twice
    assert said == (
        "tool clock: one-way offset -3000.0 ms reliable: the two least delayed samples of "
        "the last minute are 40.0 ms apart (at most 100 ms: the floor of the link's delay)"
    )
    assert clock.reliable


def test_one_way_configured_places_at_once_and_keeps_the_least_delayed_minute():
    clock = ToolClock(ClockSyncSettings(method="one_way", link_latency_s=0.0), start_ns=0)
    assert clock.due_probe(0) is None  # no probes on a one-way link
    clock.on_sample(10 * S, 1 * S)  # tool 9 s ahead, seen at once
    assert clock.offset_at(S) == pytest.approx(9 * S)
    clock.on_sample(70 * S, 61 * S)  # a minute on: the first falls out of the window
    clock.on_sample(62 * S + 3 * S, 62 * S)
    assert clock.offset_at(62 * S) == pytest.approx(9 * S)
    clock.on_sample(130 * S, 122 * S)  # only the last minute counts: 8 s now
    assert clock.offset_at(122 * S) == pytest.approx(8 * S)


def test_one_way_refuses_stamps_beyond_half_an_hour():
    clock = ToolClock(ClockSyncSettings(method="one_way", link_latency_s=0.0), start_ns=0)
    assert clock.on_sample(1_800 * S + 1, 0) == []
    assert clock.offset_at(0) is None
    assert clock.on_sample(1_800 * S, 0) != []
    assert clock.offset_at(0) == pytest.approx(1_800 * S)


def test_a_tool_that_answers_is_never_placed_one_way():
    clock = ToolClock(ClockSyncSettings(one_way_after_s=0.001))
    _settle(clock, 0, 1.0)
    assert clock.on_sample(5 * S + 7 * S, 5 * S) == []
    assert clock.method == "two_way" and clock.offset_at(5 * S) == pytest.approx(0.0, abs=1e3)


def test_none_ignores_samples():
    clock = ToolClock(ClockSyncSettings(method="none"))
    assert clock.on_sample(10 * S, 0) == [] and clock.offset_at(0) == 0.0


def test_the_robust_spread_keeps_a_reply_within_four_sigmas():
    # +-1 ms replies and one 9 ms off: the median |residual| is 2.29 ms, sigma 3.39 ms,
    # the limit 13.6 ms: all kept (a spread of the third smallest, or not scaled to a
    # sigma, would drop the 9 ms reply or the -1 ms ones)
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002, step_s=1.0))
    for k, off in enumerate((1, -1, 1, -1, 1, -1, 9)):
        _one(clock, k * 100 * MS, off * MS)
    assert sorted(p.offset_ns for p in clock._points) == sorted(
        off * MS for off in (1, -1, 1, -1, 1, -1, 9)
    )


def test_the_reliable_report_gives_the_scatter_of_its_probes():
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002, step_s=1.0))
    said = []
    for k, off in enumerate((0, 1, -1)):  # residuals 0, +1, -1 ms: rms sqrt(2/3) ms
        said += _one(clock, k * 100 * MS, off * MS)
    assert said == ["tool clock: offset +0.0 ms, drift +0.0 ppm (3 probes, scatter 0.82 ms)"]


def test_the_window_bounds_the_replies_kept():
    clock = ToolClock(ClockSyncSettings(window=3))
    for k in range(6):
        _one(clock, k * 100 * MS, 0)
    assert len(clock._points) == 3


def test_a_lucky_quick_reply_is_forgotten_after_twenty_more():
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.003))
    probe = clock.due_probe(0)
    clock.on_reply(500 * MS, probe.probe_id, 1 * MS)  # 1 ms round trip, once
    for k in range(1, 22):
        probe = clock.due_probe(k * S)
        clock.on_reply(k * S + 5 * MS + 500 * MS, probe.probe_id, k * S + 10 * MS)
    assert clock.summary(30 * S)["min_rtt_ms"] == 10.0
    assert clock.reliable  # the 10 ms replies count again


def test_a_quicker_reply_drops_the_slower_points_but_keeps_the_quick_ones():
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.003))
    for k, rtt in enumerate((10, 8)):  # within 3 ms of each other: both kept
        probe = clock.due_probe(k * S)
        clock.on_reply(k * S + rtt // 2 * MS, probe.probe_id, k * S + rtt * MS)
    assert [p.rtt_ns for p in clock._points] == [10 * MS, 8 * MS]
    probe = clock.due_probe(5 * S)
    events = clock.on_reply(5 * S + 3 * MS, probe.probe_id, 5 * S + 6 * MS)
    assert [p.rtt_ns for p in clock._points] == [8 * MS, 6 * MS]  # 10 > 6 + 3 >= 8
    assert events == [] and clock.reliable is False


def test_the_step_rule_waits_for_a_reliable_estimate():
    clock = ToolClock(ClockSyncSettings(step_s=0.05))
    _one(clock, 0, 0)
    _one(clock, 100 * MS, 0)
    _one(clock, 200 * MS, 200 * MS)  # not yet reliable: a point like any other
    assert clock.offset_at(200 * MS) == pytest.approx(200 * MS / 3, rel=1e-6)


def test_a_confirming_reply_within_half_the_jump_is_the_step():
    clock = _steady_clock()
    _one(clock, 4 * S, 140 * MS)
    # 100 ms off the line and 40 ms from the first: within half of 100 ms, the same step
    assert _one(clock, 4 * S + 100 * MS, 100 * MS) == ["tool clock stepped by +100.0 ms"]


def test_a_reply_with_no_time_on_the_link_is_still_a_reply():
    clock = ToolClock(ClockSyncSettings())
    probe = clock.due_probe(7 * S)
    clock.on_reply(8 * S, probe.probe_id, 7 * S)  # arrived the instant it was sent
    assert clock.summary(7 * S)["replies"] == 1 and clock.summary(7 * S)["min_rtt_ms"] == 0.0


def test_the_offset_of_one_exchange_is_exact_to_the_nanosecond():
    clock = ToolClock(ClockSyncSettings())
    probe = clock.due_probe(1_000)
    clock.on_reply(10**9 + 7, probe.probe_id, 1_003)  # midpoint 1001 ns (floored)
    assert clock.offset_at(1_001) == 10**9 + 7 - 1_001


def test_one_way_counts_its_wait_from_the_clocks_start():
    clock = ToolClock(ClockSyncSettings(one_way_after_s=3.0), start_ns=100 * S)
    assert clock.on_sample(102_900 * MS, 102_900 * MS) == []  # 2.9 s after the start
    assert clock.on_sample(103_000 * MS, 103_000 * MS) != []


def test_one_way_at_late_hours_is_placed():
    clock = ToolClock(ClockSyncSettings(method="one_way", link_latency_s=0.0), start_ns=0)
    assert clock.on_sample(1_001 * S, 1_000 * S) != []  # both stamps near 17 minutes
    assert clock.offset_at(1_000 * S) == 1 * S


def test_one_way_keeps_a_sample_exactly_a_minute_old_and_holds_the_offset_flat():
    clock = ToolClock(ClockSyncSettings(method="one_way", link_latency_s=0.0), start_ns=0)
    clock.on_sample(10 * S, 1 * S)  # 9 s ahead
    clock.on_sample(68 * S, 61 * S)  # 7 s ahead, exactly 60 s later: the first still counts
    assert clock.offset_at(61 * S) == 9 * S
    assert clock.offset_at(61 * S + 3_600 * S) == 9 * S  # no drift on a one-way estimate


def _at(clock: ToolClock, now_ns: int, offset_ns: int, rtt_ns: int) -> list[str]:
    """One exchange at ``now_ns`` with this round trip, split evenly (the midpoint is then
    the tool's instant: the exchange's offset is ``offset_ns`` exactly)."""
    clock._next_probe_ns = now_ns
    return _reply(clock, now_ns, offset_ns, rtt_ns // 2, rtt_ns // 2) or []


def test_a_reply_exactly_at_the_slack_is_quick_and_does_not_restart_the_step_rule():
    """Round trips of 4 and 5 ms with a 1 ms slack: all quick, none purged, so a suspect
    is kept and the next reply confirms the step."""
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.001, step_s=0.05))
    for k in range(8):
        _at(clock, k * S, 0, (4 + k % 2) * MS)
    assert clock.reliable
    assert _at(clock, 8 * S, 300 * MS, 4 * MS) == []
    assert _at(clock, 9 * S, 300 * MS, 5 * MS) == ["tool clock stepped by +300.0 ms"]


def test_a_quicker_reply_keeps_the_exchanges_exactly_at_the_new_slack():
    """6 and 7 ms round trips, then one of 5 ms with a 1 ms slack: the 7 ms ones were
    queued, the 6 ms ones are within the slack and stay, so the estimate stays reliable."""
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.001))
    for k in range(6):
        _at(clock, k * S, 0, (6 + k % 2) * MS)
    assert clock.reliable
    assert _at(clock, 6 * S, 0, 5 * MS) == []
    assert clock.reliable and clock.offset_at(6 * S) == 0.0


def test_once_queued_exchanges_are_purged_the_window_still_holds():
    """Window 3: after a purge the estimate is the mean of the newest three exchanges."""
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.0, window=3, tolerance_s=0.01))
    for k in range(3):
        _at(clock, k * S, 0, 6 * MS)
    assert clock.reliable
    # quicker: the three slow ones go, and with them the estimate, with no event
    assert _at(clock, 3 * S, 0, 4 * MS) == []
    assert not clock.reliable and clock.offset_at(3 * S) == 0.0
    for k, offset in enumerate((0, 0, 3 * MS)):
        _at(clock, (4 + k) * S, offset, 4 * MS)
    assert clock.offset_at(6 * S) == pytest.approx(1 * MS)  # (0 + 0 + 3) / 3, not / 4


def test_a_confirming_reply_exactly_half_the_jump_away_is_the_step():
    """Suspect 300 ms off, then a reply 600 ms off: 300 ms from the suspect is exactly
    half its own jump, which still confirms (the rule is 'more than half')."""
    clock = ToolClock(ClockSyncSettings(step_s=0.05))
    for k in range(5):
        _at(clock, k * S, 0, 4 * MS)
    assert _at(clock, 5 * S, 300 * MS, 4 * MS) == []
    assert _at(clock, 6 * S, 600 * MS, 4 * MS) == ["tool clock stepped by +600.0 ms"]


def test_an_exchange_exactly_at_the_outlier_limit_is_kept():
    """Eight exchanges at 0 and one 2.25 ms off: the line sits at 0.25 ms, the ninth is
    2 ms off it, exactly the limit (the tolerance, above four robust sigmas): kept."""
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002))
    for k in range(8):
        _at(clock, k * S, 0, 4 * MS)
    _at(clock, 8 * S, 2_250_000, 4 * MS)
    assert clock.offset_at(8 * S) == 250_000.0
    assert clock.summary(8 * S)["scatter_ms"] == pytest.approx(0.7071068, rel=1e-6)


def test_a_standard_error_exactly_at_the_tolerance_is_reliable():
    """+-4 ms about 0 on four exchanges: scatter 4 ms, standard error 4 / sqrt(4) = 2 ms,
    exactly the tolerance."""
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002))
    events = []
    for k, offset in enumerate((4 * MS, -4 * MS, 4 * MS, -4 * MS)):
        events = _at(clock, k * S, offset, 4 * MS)
    assert clock.reliable and clock.summary(3 * S)["scatter_ms"] == 4.0
    assert events and events[0].startswith("tool clock: offset +0.0 ms")


def _forged_first(clock: ToolClock, now_ns: int, apart_ns: int):
    """A probe at ``now_ns`` answered twice: a forger's reply 1 ms after it was sent, with
    a tool time ``apart_ns`` from the tool's own, then the tool's own reply (offset 0, a
    4 ms round trip)."""
    clock._next_probe_ns = now_ns
    probe = clock.due_probe(now_ns)
    tool_ns = now_ns + 2 * MS
    forged = clock.on_reply(tool_ns - apart_ns, probe.probe_id, now_ns + MS)
    genuine = clock.on_reply(tool_ns, probe.probe_id, now_ns + 4 * MS)
    return forged, genuine


def test_a_second_reply_with_another_tool_time_drops_both_and_is_said():
    """The forger answers first, 255 ms off: both replies go, the estimate is the tool's,
    and the event names it at the 1st, 10th and 100th forged reply only."""
    clock = ToolClock(ClockSyncSettings(step_s=0.05))
    for k in range(6):
        _at(clock, k * S, 0, 4 * MS)
    assert clock.reliable and clock.offset_at(6 * S) == 0.0
    said = []
    for k in range(100):
        forged, genuine = _forged_first(clock, (6 + k) * S, 255 * MS)
        assert forged == []  # the first reply alone is a plain exchange (a suspect here)
        said += genuine
    assert clock.replies_conflicting == 100 and clock.steps == 0
    assert [str(e) for e in said] == [
        f"tool clock: two replies to probe {p}, +255.0 ms apart: a forged reply on the "
        f"MWD link, both dropped ({n} so far)"
        for p, n in ((6 % 256, 1), (15, 10), (105 % 256, 100))
    ]
    assert all(kind_of(e) is EventKind.CLOCK for e in said)
    assert clock.reliable and clock.offset_at(106 * S) == 0.0
    assert clock.summary(106 * S)["replies_conflicting"] == 100


def test_a_forged_reply_taken_into_the_fit_leaves_it_with_the_tool_s_own():
    """The forger's first reply, 1 ms off (no step to suspect), enters the fit; the tool's
    reply to the same probe takes it out again."""
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.0005))
    for k in range(3):
        _at(clock, k * S, 0, 4 * MS)
    clock._next_probe_ns = 3 * S
    probe = clock.due_probe(3 * S)
    for _ in range(2):  # the same reply twice: a duplicate, not a forgery
        clock.on_reply(3 * S + 2 * MS, probe.probe_id, 3 * S + 4 * MS)
    assert clock.replies_conflicting == 0 and clock.summary(3 * S)["replies_unmatched"] == 1
    forged, genuine = _forged_first(clock, 4 * S, 1 * MS)
    assert forged == [] and genuine and clock.replies_conflicting == 1
    assert clock.offset_at(4 * S) == 0.0 and clock.scatter_ns == 0.0


def test_a_reply_within_the_tolerance_of_the_first_is_a_duplicate():
    clock = ToolClock(ClockSyncSettings(tolerance_s=0.002))
    for k in range(4):
        _at(clock, k * S, 0, 4 * MS)
    _forged_first(clock, 4 * S, 2 * MS)  # 2 ms apart from the genuine: within 2 ms
    assert clock.replies_conflicting == 0
    _forged_first(clock, 5 * S, -2 * MS - 1)  # just beyond
    assert clock.replies_conflicting == 1


def test_a_second_answer_to_an_older_probe_is_unmatched_and_removes_nothing():
    """A forger answering stale probes (its backlog) cannot take the tool's exchanges out."""
    clock = ToolClock(ClockSyncSettings())
    for k in range(8):
        _at(clock, k * S, 0, 4 * MS)
    before = clock.summary(8 * S)
    assert clock.on_reply(500 * MS, 2, 8 * S) == []
    assert clock.replies_conflicting == 0 and clock.replies_unmatched == 1
    assert clock.summary(8 * S) == {**before, "replies_unmatched": 1}
    assert clock.on_reply(500 * MS, 7, 8 * S + MS) != []  # the probe answered last


def test_a_forged_reply_quicker_than_the_tool_purges_nothing_for_good():
    """The forger answers within 1 ms, the tool in 60 ms: the quick reply would make every
    kept exchange look queued; once the tool's reply to the same probe shows it forged,
    the estimate is put back as it was (points, reliability, shortest round trip)."""
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.003))
    for k in range(6):
        _at(clock, k * S, 0, 60 * MS)
    before = clock.summary(6 * S)
    for k in range(6, 16):
        clock._next_probe_ns = k * S
        probe = clock.due_probe(k * S)
        clock.on_reply(k * S - 255 * MS, probe.probe_id, k * S + MS)
        assert not clock.reliable  # for now: the quick reply purged the tool's exchanges
        clock.on_reply(k * S + 30 * MS, probe.probe_id, k * S + 60 * MS)
        assert clock.summary(6 * S) == {
            **before,
            "probes_sent": k + 1,
            "replies": k + 1,
            "replies_conflicting": k - 5,
        }
    assert _at(clock, 16 * S, 0, 60 * MS) == [] and clock.reliable
    assert clock.offset_at(16 * S) == 0.0 and clock.summary(16 * S)["min_rtt_ms"] == 60.0


def test_a_reply_one_nanosecond_past_a_one_second_slack_is_queued():
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=1.0, tolerance_s=0.01))
    for k in range(3):
        _at(clock, k * S, 0, 4 * MS)
    clock._next_probe_ns = 3 * S
    probe = clock.due_probe(3 * S)
    half = (4 * MS + S) // 2  # a round trip of 4 ms + 1 s + 1 ns: 1 ns past the slack
    assert clock.on_reply(3 * S + half + 10 * MS, probe.probe_id, 3 * S + 2 * half + 1) == []
    assert clock.offset_at(3 * S) == 0.0  # left out
    _at(clock, 5 * S, 4 * MS, 4 * MS + S)  # exactly at the slack: kept
    assert clock.offset_at(5 * S) == pytest.approx(1 * MS)


def test_a_second_reply_one_nanosecond_past_a_one_second_tolerance_is_a_forgery():
    clock = ToolClock(ClockSyncSettings(tolerance_s=1.0, step_s=5.0))
    for k in range(3):
        _at(clock, k * S, 0, 4 * MS)
    _forged_first(clock, 3 * S, S)  # exactly the tolerance apart: a duplicate
    assert clock.replies_conflicting == 0
    _forged_first(clock, 4 * S, S + 1)
    assert clock.replies_conflicting == 1


def test_after_a_forgery_a_third_reply_to_the_probe_is_unmatched():
    clock = ToolClock(ClockSyncSettings())
    for k in range(3):
        _at(clock, k * S, 0, 4 * MS)
    _forged_first(clock, 3 * S, 255 * MS)
    probe_id = clock.probes_sent - 1
    assert clock.on_reply(3 * S + 2 * MS, probe_id, 3 * S + 5 * MS) == []
    assert clock.replies_unmatched == 1 and clock.replies_conflicting == 1


def _forged_then(clock: ToolClock, now_ns: int) -> None:
    """A forged reply and the tool's own to one probe: the estimate put back."""
    _forged_first(clock, now_ns, 255 * MS)
    assert clock.replies_conflicting >= 1


def test_an_estimate_put_back_keeps_its_window():
    clock = ToolClock(ClockSyncSettings(window=3, tolerance_s=0.01))
    for k in range(3):
        _at(clock, k * S, 0, 4 * MS)
    _forged_then(clock, 3 * S)
    for k, offset in enumerate((0, 0, 3 * MS)):
        _at(clock, (4 + k) * S, offset, 4 * MS)
    assert clock.offset_at(6 * S) == pytest.approx(1 * MS)  # the newest three


def test_an_estimate_put_back_keeps_its_shortest_round_trip_and_its_memory():
    """2 ms round trips, a forgery put back, then the link slows to 6 ms: queued at first
    (the 2 ms ones are remembered), taken once the last 20 round trips are all slow."""
    clock = ToolClock(ClockSyncSettings(rtt_slack_s=0.003, tolerance_s=0.01))
    for k in range(3):
        _at(clock, k * S, 0, 2 * MS)
    _forged_then(clock, 3 * S)
    _at(clock, 4 * S, 1 * MS, 6 * MS)
    assert clock.offset_at(4 * S) == 0.0  # queued: the 2 ms round trips are remembered
    for k in range(5, 30):
        _at(clock, k * S, 1 * MS, 6 * MS)
    assert clock.summary(30 * S)["min_rtt_ms"] == 6.0
    assert clock.offset_at(30 * S) == pytest.approx(1 * MS, abs=0.5 * MS)
