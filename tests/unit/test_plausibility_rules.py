"""The MWD plausibility check and the steady-level rule it and fusion share, on an observed
bit speed set by hand: where the observed bit is steady (range within 2 % of the level, or
of 1 rad/s below it, from 3 samples) over 0.25 s either side of an MWD sample, the sample
must lie within the tolerance (once the observer's history covers the quarter second before
the sample); the MWD is suspect once a fifth of at least 20 checks in the last 2 s failed."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from controller.core import PlausibilityCheck, steady_level
from controller.delay_line import DelayLine

MS = 1_000_000
S = 1_000_000_000


@dataclass
class ObservedBit:
    """The part of the surface observer the check reads: the observed z over bit time."""

    line: DelayLine = field(
        default_factory=lambda: DelayLine(horizon_s=60.0, window_s=0.01, max_extrapolation_s=0.05)
    )

    @property
    def newest_ns(self):
        return self.line.newest_ns

    def fill(self, t0_ns: int, t1_ns: int, z, step_ns: int = 5 * MS) -> None:
        for t in range(t0_ns, t1_ns, step_ns):
            self.line.push(t, z(t))


def test_a_steady_stretch_gives_the_middle_of_its_range():
    bit = ObservedBit()
    bit.fill(0, S, lambda t: (10.0, 10.05, 10.19, 10.1)[(t // (5 * MS)) % 4])
    assert steady_level(bit, 500 * MS, 250 * MS) == pytest.approx(10.095)


def test_two_percent_of_the_level_is_steady_and_just_more_is_not():
    bit = ObservedBit()
    bit.fill(0, S, lambda t: 10.0 if (t // (5 * MS)) % 2 else 10.2)
    assert steady_level(bit, 500 * MS, 250 * MS) == pytest.approx(10.1)  # 0.2 <= 0.02 * 10.1
    wider = ObservedBit()
    wider.fill(0, S, lambda t: 10.0 if (t // (5 * MS)) % 2 else 10.25)
    assert steady_level(wider, 500 * MS, 250 * MS) is None


def test_below_one_rad_s_the_scale_is_one():
    bit = ObservedBit()
    bit.fill(0, S, lambda t: 0.3 if (t // (5 * MS)) % 2 else 0.319)  # 0.019 <= 0.02 * 1
    assert steady_level(bit, 500 * MS, 250 * MS) == pytest.approx(0.3095)
    assert steady_level(bit, 500 * MS, 250 * MS, scale=-0.5) == pytest.approx(0.3095)
    negative = ObservedBit()
    negative.fill(0, S, lambda t: -20.0 if (t // (5 * MS)) % 2 else -20.39)  # |level| scales
    assert steady_level(negative, 500 * MS, 250 * MS) == pytest.approx(-20.195)


def test_the_scale_given_replaces_the_level():
    bit = ObservedBit()
    bit.fill(0, S, lambda t: 10.0 if (t // (5 * MS)) % 2 else 10.3)
    assert steady_level(bit, 500 * MS, 250 * MS) is None  # 0.3 > 0.02 * 10.15
    assert steady_level(bit, 500 * MS, 250 * MS, scale=20.0) == pytest.approx(10.15)


def test_three_samples_are_needed():
    bit = ObservedBit()
    for t in (400 * MS, 500 * MS):
        bit.line.push(t, 10.0)
    assert steady_level(bit, 450 * MS, 100 * MS) is None
    bit.line.push(550 * MS, 10.0)
    assert steady_level(bit, 450 * MS, 100 * MS) == 10.0  # the reach includes its ends


def _checked(mwd_values, observed=8.0, tolerance=3.0, spacing_ns=50 * MS):
    """MWD samples ``spacing_ns`` apart from 1 s on, against a bit observed steady at
    ``observed`` until the observer covers them all."""
    bit = ObservedBit()
    check = PlausibilityCheck(bit, tolerance)
    times = [S + k * spacing_ns for k in range(len(mwd_values))]
    for t, z in zip(times, mwd_values, strict=True):
        check.add(t, z)
    bit.fill(0, times[-1] + 300 * MS, lambda t: observed)
    return check


@pytest.mark.parametrize(
    ("bad", "total", "suspect"),
    [(4, 20, True), (3, 20, False), (19, 19, False), (5, 25, True), (4, 21, False)],
)
def test_suspect_once_a_fifth_of_at_least_twenty_checks_failed(bad, total, suspect):
    values = [8.0] * (total - bad) + [11.5] * bad  # 3.5 rad/s off: beyond the tolerance
    check = _checked(values)
    assert check.suspect() is suspect
    assert check.counts() == {"checked": total, "failed": bad}


def test_a_sample_exactly_at_the_tolerance_passes():
    check = _checked([11.0] * 20)  # 3.0 off, the tolerance itself
    assert not check.suspect()
    assert check.counts()["failed"] == 0


def test_only_the_last_two_seconds_of_checks_count():
    # 10 bad checks, then 3 s later 20 good ones: the bad fall out of the window
    values = [11.5] * 10 + [8.0] * 20
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    times = [S + k * 50 * MS for k in range(10)] + [4 * S + k * 50 * MS for k in range(20)]
    for t, z in zip(times, values, strict=True):
        check.add(t, z)
    bit.fill(0, times[-1] + 300 * MS, lambda t: 8.0)
    assert not check.suspect()
    assert check.counts() == {"checked": 30, "failed": 10}
    recent = PlausibilityCheck(bit, 3.0)  # the same ten bad ones within 2 s are a verdict
    for k in range(20):
        recent.add(S + k * 50 * MS, 8.0)
    for k in range(10):
        recent.add(2 * S + k * 50 * MS, 11.5)
    assert recent.suspect()


def test_a_sample_waits_until_the_observer_covers_a_quarter_second_past_it():
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    for k in range(25):
        check.add(S + k * 10 * MS, 20.0)  # all bad, from 1.0 to 1.24 s
    bit.fill(0, S + 240 * MS + 250 * MS, lambda t: 8.0)  # observed up to 1.485 s
    check.suspect()
    assert check.counts()["checked"] == 24  # the last one needs 1.49 s
    bit.fill(S + 490 * MS, S + 495 * MS, lambda t: 8.0)
    assert check.suspect() and check.counts()["checked"] == 25


@pytest.mark.parametrize(("first_ms", "judged"), [(750, True), (751, False)])
def test_a_sample_is_judged_only_once_the_observer_saw_its_reach_before_it(first_ms, judged):
    """The observer's first stretch (a start in a transient) holds no verdict on samples
    whose quarter second before it the observer did not see."""
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    check.add(S, 20.0)  # 12 rad/s off the observed bit
    bit.fill(first_ms * MS, S + 300 * MS, lambda t: 8.0)
    check.suspect()
    assert check.counts() == {"checked": int(judged), "failed": int(judged)}


def test_during_stick_slip_nothing_is_judged():
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    for k in range(30):
        check.add(S + k * 50 * MS, 20.0)
    bit.fill(0, 3 * S, lambda t: 0.0 if (t // (200 * MS)) % 2 else 15.0)  # not steady
    assert not check.suspect()
    assert check.counts() == {"checked": 0, "failed": 0}


def test_between_one_and_two_rad_s_the_scale_is_the_level():
    bit = ObservedBit()
    bit.fill(0, S, lambda t: 1.5 if (t // (5 * MS)) % 2 else 1.535)  # 0.035 > 0.02 * 1.52
    assert steady_level(bit, 500 * MS, 250 * MS) is None


def test_an_unsteady_stretch_does_not_hold_up_the_checks_after_it():
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    check.add(S, 11.5)  # during a transient: not judged
    for k in range(20):
        check.add(3 * S + k * 50 * MS, 11.5)  # steady: judged, all bad
    bit.fill(0, 2 * S, lambda t: 0.0 if (t // (100 * MS)) % 2 else 15.0)
    bit.fill(2 * S, 5 * S, lambda t: 8.0)
    assert check.suspect()  # one call judges all that are due
    assert check.counts() == {"checked": 20, "failed": 20}


def test_a_check_exactly_two_seconds_before_the_newest_still_counts():
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    for _ in range(4):
        check.add(S, 11.5)  # four bad checks at 1 s
    for k in range(16):
        check.add(S + 50 * MS + k * round(1.95e9 / 15), 8.0)  # good ones up to 3 s
    bit.fill(0, 4 * S, lambda t: 8.0)
    assert check.suspect()  # 4 of 20 within [1 s, 3 s]: a fifth


def test_a_range_of_exactly_two_percent_of_the_scale_is_steady():
    bit = ObservedBit()
    bit.fill(0, S, lambda t: (10.0, 11.0)[(t // (5 * MS)) % 2])
    assert steady_level(bit, 500 * MS, 250 * MS, scale=50.0) == 10.5  # 1.0 = 2 % of 50
    assert steady_level(bit, 500 * MS, 250 * MS, scale=49.0) is None


def test_the_samples_awaiting_a_verdict_are_at_most_ten_thousand():
    check = PlausibilityCheck(ObservedBit(), 3.0)
    for k in range(10_001):
        check.add(k * MS, 8.0)
    assert len(check._due) == 10_000 and check._due[0] == (MS, 8.0)  # the oldest dropped


def _judged(pairs, bias=0.0):
    """MWD samples 50 ms apart from 1 s (value, observed there), judged at once."""
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0, bias)
    for k, (z, _) in enumerate(pairs):
        check.add(S + k * 50 * MS, z)
    observed = [o for _, o in pairs]
    bit.fill(0, S + len(pairs) * 50 * MS + 300 * MS, lambda t: observed[0])
    return check


@pytest.mark.parametrize(
    ("pairs", "mean"),
    [
        ([(9.0, 8.0)] * 16 + [(12.0, 8.0)] * 4, 1.0),  # the four beyond the band left out
        ([(9.0, 8.0)], 1.0),  # one check within the band: its own difference
        ([(12.0, 8.0)] * 3, 0.0),  # none within the band: no mean
    ],
    ids=["sixteen-and-four-beyond", "one", "none-within"],
)
def test_the_mean_difference_is_of_the_checks_within_the_band_exactly(pairs, mean):
    check = _judged(pairs)
    check.suspect()
    assert check.mean_difference() == mean


def test_a_mean_exactly_at_the_bias_is_not_yet_suspect():
    assert not _judged([(9.0, 8.0)] * 20, bias=1.0).suspect()
    assert _judged([(9.0, 8.0)] * 20, bias=0.999).suspect()


def test_a_sample_the_observer_has_not_covered_does_not_hold_up_the_next():
    bit = ObservedBit()
    check = PlausibilityCheck(bit, 3.0)
    check.add(S, 8.0)  # its quarter second before: not yet observed
    check.add(S + 100 * MS, 8.0)  # from 850 ms: observed
    bit.fill(800 * MS, S + 400 * MS, lambda t: 8.0)
    check.suspect()
    assert check.counts()["checked"] == 1
