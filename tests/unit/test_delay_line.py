"""The timestamped delay line: centred fits, reordering, gaps, noise."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from controller.delay_line import EXTRAPOLATED, INTERPOLATED, UNAVAILABLE, DelayLine


def _signal(t: float) -> tuple[float, float]:
    return 20.0 + 5.0 * math.sin(3.0 * t), 15.0 * math.cos(3.0 * t)


def _filled(times_s, noise=0.0, seed=0):
    line = DelayLine(horizon_s=2.0, window_s=0.04, max_extrapolation_s=0.05)
    rng = random.Random(seed)
    for t in times_s:
        line.push(int(t * 1e9), _signal(t)[0] + rng.gauss(0.0, noise))
    return line


def test_value_and_derivative_at_the_query_instant_with_jittered_samples():
    rng = random.Random(1)
    times = [k * 0.005 + rng.uniform(-0.001, 0.001) for k in range(400)]
    line = _filled(times)
    for t in (0.5, 0.777, 1.2):
        v = line.evaluate(int(t * 1e9))
        z, zdot = _signal(t)
        assert v.kind == INTERPOLATED
        assert v.z == pytest.approx(z, abs=1e-3)
        assert v.zdot == pytest.approx(zdot, abs=0.05)


def test_arrival_order_does_not_matter():
    times = [k * 0.005 for k in range(300)]
    shuffled = times[:]
    random.Random(2).shuffle(shuffled)
    a, b = _filled(times), _filled(shuffled)
    for t in (0.4, 0.9):
        assert a.evaluate(int(t * 1e9)) == b.evaluate(int(t * 1e9))


def test_duplicates_and_samples_older_than_the_horizon_are_refused():
    line = _filled([k * 0.005 for k in range(1000)])
    assert not line.push(int(2.0 * 1e9), 1.0)  # same instant as a held sample
    assert not line.push(0, 1.0)  # 5 s old, horizon 2 s
    assert line.push(int(4.9975 * 1e9), 1.0)


def test_gap_after_the_query_extrapolates_then_gives_up():
    line = _filled([k * 0.005 for k in range(200)])  # up to 0.995 s
    near = line.evaluate(int(1.02 * 1e9))
    assert near.kind == EXTRAPOLATED
    assert near.z == pytest.approx(_signal(1.02)[0], abs=0.05)
    assert line.evaluate(int(1.2 * 1e9)).kind == UNAVAILABLE
    assert DelayLine(1.0, 0.04, 0.05).evaluate(0).kind == UNAVAILABLE


def test_noise_and_quantisation_are_averaged_out_of_the_derivative():
    times = [k * 0.005 for k in range(400)]
    line = _filled(times, noise=0.02)
    errors = [line.evaluate(int(t * 1e9)).zdot - _signal(t)[1] for t in np.linspace(0.3, 1.6, 50)]
    # a two-sample difference would have noise 0.02 * sqrt(2) / 0.01 ~ 2.8 rad/s^2
    assert float(np.std(errors)) < 1.0


def _line(samples_s, z_of_t, window_s=0.1, extrapolation_s=0.1):
    line = DelayLine(horizon_s=5.0, window_s=window_s, max_extrapolation_s=extrapolation_s)
    for t in samples_s:
        line.push(round(t * 1e9), z_of_t(t))
    return line


def test_extrapolation_is_the_least_squares_line_of_the_last_window():
    """Past the newest sample: the straight line fitted (numpy.polyfit, degree 1) to the
    samples of the last full window (2 x half window = 0.1 s), read at the query, with its
    slope as z' in rad/s^2."""
    times = np.arange(0.0, 1.0001, 0.005)
    line = _line(times, lambda t: 3.0 + 2.0 * t + 4.0 * t * t)  # curved: a line is not exact
    query = 1.06
    got = line.evaluate(round(query * 1e9))
    kept = times[times >= 1.0 - 0.1 - 1e-12]
    slope, offset = np.polyfit(kept - query, 3.0 + 2.0 * kept + 4.0 * kept**2, 1)
    assert got.kind == EXTRAPOLATED and got.samples == kept.size
    assert got.z == pytest.approx(offset, abs=1e-9)
    assert got.zdot == pytest.approx(slope, abs=1e-7)
    # on a straight line, exact: z' is the line's slope in rad/s per second
    straight = _line(times, lambda t: 1.0 - 7.0 * t).evaluate(round(query * 1e9))
    assert straight.z == pytest.approx(1.0 - 7.0 * query) and straight.zdot == pytest.approx(-7.0)


def test_extrapolation_stops_at_its_limit_and_needs_two_samples():
    line = _line(np.arange(0.0, 1.0001, 0.005), lambda t: t)
    assert line.evaluate(round(1.099 * 1e9)).kind == EXTRAPOLATED  # 99 ms past the newest
    late = line.evaluate(round(1.101 * 1e9))
    assert (late.kind, late.reason) == (UNAVAILABLE, "late")
    lonely = _line([0.0, 0.5], lambda t: t)  # one sample in the last window
    assert lonely.evaluate(round(0.52 * 1e9)).kind == UNAVAILABLE


def test_a_thin_window_is_widened_up_to_four_times_then_it_is_a_gap():
    """Half window 0.05 s: samples 0.16 s either side of the query need the window widened
    to 4 x 0.05 = 0.2 s and interpolate; 0.21 s either side is a gap."""
    z = lambda t: 5.0 + 2.0 * t  # noqa: E731 - a line: any fit of it is exact
    for reach, kind in ((0.16, INTERPOLATED), (0.21, UNAVAILABLE)):
        q = 2.0
        times = [q - reach - 0.01, q - reach, q + reach]  # three samples, one after q
        got = _line(times, z).evaluate(round(q * 1e9))
        assert got.kind == kind, reach
        if kind == INTERPOLATED:
            assert got.samples == 3 and got.z == pytest.approx(z(q))
            assert got.zdot == pytest.approx(2.0)
        else:
            assert got.reason == "gap"


def test_a_fit_needs_three_samples_with_one_on_each_side():
    z = lambda t: 1.0 + t  # noqa: E731
    q = 1.0
    two = _line([q - 0.01, q + 0.01, q + 0.3], z).evaluate(round(q * 1e9))
    assert two.kind == UNAVAILABLE  # two near, the third beyond every widening
    three = _line([q - 0.02, q - 0.01, q + 0.01], z).evaluate(round(q * 1e9))
    assert three.kind == INTERPOLATED and three.samples == 3  # the first window is enough
    one_side = _line([q - 0.03, q - 0.02, q - 0.01, q + 0.4], z).evaluate(round(q * 1e9))
    assert one_side.kind == UNAVAILABLE  # nothing after q within reach: a gap, not a fit


def test_the_centred_fit_is_exact_for_a_parabola():
    times = np.arange(0.0, 2.0, 0.005)
    line = _line(times, lambda t: 3.0 - t + 0.5 * t * t)
    got = line.evaluate(round(1.2345 * 1e9))
    assert got.z == pytest.approx(3.0 - 1.2345 + 0.5 * 1.2345**2, abs=1e-9)
    assert got.zdot == pytest.approx(-1.0 + 1.2345, abs=1e-7)


def test_what_an_unavailable_value_says():
    from controller.delay_line import DelayedValue

    empty = DelayLine(1.0, 0.04, 0.05)
    assert empty.evaluate(0) == DelayedValue(0.0, 0.0, UNAVAILABLE, 0, "late")
    line = _line([0.0, 0.5, 1.0], lambda t: 3.0)
    assert line.evaluate(round(0.25 * 1e9)) == DelayedValue(0.0, 0.0, UNAVAILABLE, 0, "gap")
    assert line.evaluate(round(2.0 * 1e9)) == DelayedValue(0.0, 0.0, UNAVAILABLE, 0, "late")
    assert line.span(round(0.1 * 1e9), round(0.2 * 1e9))[2] == 0
    lo, hi, count = line.span(0, round(0.5 * 1e9))
    assert (lo, hi, count) == (3.0, 3.0, 2)


def test_a_sample_at_the_query_instant_counts_on_both_sides():
    line = _line([0.98, 0.99, 1.0], lambda t: 2.0 * t)
    got = line.evaluate(round(1.0 * 1e9))
    assert got.kind == INTERPOLATED and got.z == pytest.approx(2.0)


def test_the_horizon_keeps_a_sample_exactly_its_length_old():
    line = DelayLine(horizon_s=1.0, window_s=0.04, max_extrapolation_s=0.05)
    assert line.push(2_000_000_000, 1.0)
    assert line.push(1_000_000_000, 1.0)  # exactly the horizon old: kept
    assert not line.push(999_999_999, 1.0)  # a nanosecond older: refused
    assert len(line) == 2


@pytest.mark.parametrize(
    "args", [(0.0, 0.1, 0.05), (1.0, 0.0, 0.05), (1.0, 0.1, -0.01), (-1.0, -1.0, -1.0)]
)
def test_bad_line_settings_are_refused(args):
    with pytest.raises(ValueError, match="horizon and window must be > 0"):
        DelayLine(*args)


def test_a_recent_duplicate_instant_is_refused_and_changes_nothing():
    line = _line([0.0, 0.01, 0.02], lambda t: 1.0)
    assert not line.push(round(0.01 * 1e9), 99.0)
    assert len(line) == 3 and line.span(0, round(0.02 * 1e9))[:2] == (1.0, 1.0)


def test_the_first_window_is_used_when_it_holds_enough():
    """Samples every 30 ms: the first window (+-50 ms) holds 4 around 1.0 s, the second
    (+-100 ms) would hold 7: the count says which one fitted."""
    times = np.arange(0.0, 2.0, 0.03)
    got = _line(times, lambda t: 4.0 - t).evaluate(round(1.0 * 1e9))
    inside = np.count_nonzero(np.abs(times - 1.0) <= 0.05 + 1e-12)
    assert got.kind == INTERPOLATED and got.samples == inside == 4
    assert got.z == pytest.approx(3.0) and got.zdot == pytest.approx(-1.0, rel=1e-12)


def test_a_window_that_starts_at_the_query_needs_that_sample_on_both_sides():
    got = _line([1.0, 1.01, 1.02, 1.5], lambda t: 2.0 * t).evaluate(round(1.0 * 1e9))
    assert got.kind == INTERPOLATED and got.z == pytest.approx(2.0)


def test_three_samples_of_a_parabola_are_fitted_exactly():
    z = lambda t: 1.0 + 2.0 * t + 30.0 * t * t  # noqa: E731
    got = _line([0.99, 1.0, 1.02], z).evaluate(round(1.005 * 1e9))
    assert got.samples == 3
    assert got.z == pytest.approx(z(1.005), rel=1e-12)
    assert got.zdot == pytest.approx(2.0 + 60.0 * 1.005, rel=1e-9)


def test_extrapolation_reaches_exactly_its_limit_and_no_further():
    line = _line(np.arange(0.0, 1.0001, 0.005), lambda t: t, extrapolation_s=0.1)
    newest = round(1.0 * 1e9)
    assert line.evaluate(newest + 100_000_000).kind == EXTRAPOLATED
    assert line.evaluate(newest + 100_000_001).kind == UNAVAILABLE
    two = _line([0.9, 1.0], lambda t: 5.0 * t)  # two samples in the last window: enough
    got = two.evaluate(round(1.05 * 1e9))
    assert got.kind == EXTRAPOLATED and got.samples == 2 and got.z == pytest.approx(5.25)


def test_spans_count_the_samples_inside_whatever_comes_before():
    line = _line(np.arange(0.0, 1.0, 0.1), lambda t: t)
    lo, hi, count = line.span(round(0.45 * 1e9), round(0.75 * 1e9))
    assert (lo, hi, count) == (pytest.approx(0.5), pytest.approx(0.7), 3)
    many = _line(np.arange(0.0, 2.0, 0.005), lambda t: t).evaluate(round(1.5 * 1e9))
    assert many.samples == 21  # +-50 ms at 5 ms: not the index of the window's end


def test_no_extrapolation_at_all_is_a_valid_setting():
    line = DelayLine(horizon_s=1.0, window_s=0.04, max_extrapolation_s=0.0)
    line.push(0, 1.0)
    line.push(10_000_000, 1.0)
    assert line.evaluate(10_000_001).kind == UNAVAILABLE


def test_the_derivative_is_in_rad_s_per_second_to_the_last_digit():
    got = _line(np.arange(0.0, 2.0, 0.005), lambda t: 7.0 * t).evaluate(round(1.2 * 1e9))
    assert got.zdot == pytest.approx(7.0, rel=1e-12)
    late = _line(np.arange(0.0, 1.0001, 0.005), lambda t: 7.0 * t).evaluate(round(1.05 * 1e9))
    assert late.zdot == pytest.approx(7.0, rel=1e-12)


@pytest.mark.parametrize(
    ("horizon", "window", "extrapolation"), [(0.0, 0.1, 0.0), (1.0, 0.0, 0.0), (1.0, 0.1, -0.1)]
)
def test_a_line_without_a_horizon_or_window_is_refused_saying_why(horizon, window, extrapolation):
    with pytest.raises(ValueError) as refused:
        DelayLine(horizon, window, extrapolation)
    assert str(refused.value) == "horizon and window must be > 0, extrapolation >= 0"


def test_a_window_of_two_samples_widens_until_it_holds_three():
    # samples 30 ms apart, window +-20 ms: at 1.005 s the windows of +-20 and +-40 ms hold
    # the two samples around it only (0.99, 1.02 s); +-60 ms holds four
    line = DelayLine(horizon_s=5.0, window_s=0.04, max_extrapolation_s=0.05)
    times = [k * 0.03 for k in range(60)]
    for t in times:
        line.push(round(t * 1e9), (t - 1.0) ** 2)
    value = line.evaluate(round(1.005e9))
    assert value.kind == INTERPOLATED and value.samples == 4
    # samples of a parabola: the quadratic fit is exact
    assert value.z == pytest.approx(0.005**2, abs=1e-9)
    assert value.zdot == pytest.approx(2 * 0.005, abs=1e-6)
