"""Drilling metrics against signals whose answers are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from hil.evaluation.metrics import (
    SETTLE_BAND,
    request_in_force,
    run_metrics,
    summarize,
    tracking,
)


def test_tracking_metrics_of_a_known_signal():
    t = np.arange(0.0, 60.0, 0.01)
    z = np.where(t < 2.0, 0.0, 5.0)  # stuck for 2 s, then on the request
    z[(t >= 10.0) & (t < 10.5)] = 5.0 * (1.0 + 2.0 * SETTLE_BAND)  # one excursion out
    torque = np.where(t < 2.0, 12_000.0, 7_600.0)
    torque[t == 1.0] = -13_000.0  # the peak counts in absolute value
    m = tracking(t, z, torque, 5.0)
    assert m["stuck_s"] == pytest.approx(2.0, abs=0.011)
    assert m["settle_s"] == pytest.approx(10.5, abs=0.011)
    assert m["peak_surface_torque"] == 13_000.0
    assert m["bit_speed_error"] == pytest.approx(0.0, abs=1e-12)
    assert tracking(t, z * 1.02, torque, 5.0)["bit_speed_error"] == pytest.approx(0.02)


def test_a_run_that_ends_outside_the_band_has_not_settled():
    t = np.arange(0.0, 10.0, 0.01)
    z = 5.0 + np.sin(t)  # +-20 %, never within 5 % for good
    assert tracking(t, z, np.zeros_like(t), 5.0)["settle_s"] is None
    assert tracking(t, np.full_like(t, 5.0), np.zeros_like(t), 5.0)["settle_s"] == 0.0


def test_a_request_must_be_positive():
    t = np.arange(0.0, 1.0, 0.1)
    with pytest.raises(ValueError, match="requested"):
        tracking(t, t, t, 0.0)


def test_ssi_is_the_field_index():
    t = np.arange(0.0, 20.0, 0.01)
    z = 5.0 + 0.5 * np.sin(2.0 * t)
    assert summarize(t, z, z)["ssi"] == pytest.approx(0.1, rel=1e-2)  # (5.5 - 4.5) / (2 * 5)


def test_the_window_takes_the_same_samples_on_any_time_base():
    """A 1 ms grid from 0, and the same grid from a trace's epoch (an offset in integer ns,
    then seconds): the last half must hold the same samples on both, whatever the
    rounding of each base puts on the window's edge."""
    import numpy as np

    from hil.evaluation.metrics import summarize

    k = np.arange(4509)
    rng = np.random.default_rng(0)
    for offset_ns in rng.integers(1_000_000_000, 10_000_000_000, 200):
        edge = 4508 - int(np.sum((k * 1e-3) >= 4.508 - 2.254))  # the first kept sample, less one
        z = np.where(k == edge + 1, 0.05, 8.0)
        run = summarize(k * 1e-3, z, z)
        trace = summarize((offset_ns + k * 1_000_000) * 1e-9, z, z)
        assert trace["bit_speed_min"] == run["bit_speed_min"], offset_ns


def _trace(last_half, first_half_value=8.0):
    """101 samples at 0.1 s over 10 s: the first 50 at ``first_half_value``, the last 51
    (5.0 s to 10.0 s, the default window) as given."""
    t = np.round(np.arange(101) * 0.1, 10)
    z = np.concatenate([np.full(50, first_half_value), np.asarray(last_half, float)])
    return t, z


def test_summarize_by_hand_on_a_window_with_a_positive_minimum():
    last = np.full(51, 6.0)
    last[10], last[20] = 2.0, 10.0  # min 2, max 10, mean 6
    t, z = _trace(last, first_half_value=100.0)  # outside the window: must not count
    y = np.where(t >= 5.0, np.where(t >= 7.5, 0.003, -0.001), 1.0)
    m = summarize(t, z, y)
    assert (m["bit_speed_min"], m["bit_speed_max"]) == (2.0, 10.0)
    assert m["bit_speed_mean"] == pytest.approx(6.0)
    assert m["ssi"] == pytest.approx((10.0 - 2.0) / (2 * 6.0))  # not (max + min) / (2 mean)
    assert m["axial_p2p"] == pytest.approx(0.004)
    assert m["stick_fraction"] == 0.0 and m["stick_slip"] is False
    assert m["window_s"] == pytest.approx(5.0)


def test_the_stick_threshold_is_0_1_rad_s_inclusive_and_in_absolute_value():
    last = np.full(51, 8.0)
    last[:3] = [0.1, -0.1, 0.1001]  # two at the threshold (stuck), one just above it
    m = summarize(*_trace(last), np.zeros(101))
    assert m["stick_fraction"] == pytest.approx(2 / 51)


def test_stick_slip_is_one_percent_of_the_window_stuck():
    t = np.round(np.arange(2001) * 0.01, 10)  # 20 s: the window is the last 1001 samples
    z = np.full(2001, 8.0)
    z[-10:] = 0.0  # 10 of 1001: just under 1 %
    assert summarize(t, z, z)["stick_slip"] is False
    z[-11:] = 0.0  # 11 of 1001: just over
    assert summarize(t, z, z)["stick_slip"] is True


def test_an_explicit_window_takes_its_last_seconds():
    t, z = _trace(np.linspace(1.0, 6.0, 51))
    m = summarize(t, z, z, window_s=1.0)  # 9.0 s to 10.0 s: the last 11 samples
    assert m["bit_speed_min"] == pytest.approx(5.0) and m["window_s"] == 1.0
    with pytest.raises(ValueError, match="window"):
        summarize(t, z, z, window_s=20.0)
    assert summarize(t, np.zeros(101), z)["ssi"] is None  # a stalled bit has no severity


def test_run_metrics_is_summarize_and_tracking_over_the_same_window():
    from hil.evaluation.metrics import run_metrics

    t = np.round(np.arange(1001) * 0.01, 10)  # 10 s
    z = np.where(t < 1.0, 0.0, 5.0)
    z[-100:] = 5.5  # the last second 10 % fast
    torque = np.where(t < 1.0, 12_000.0, 7_000.0)
    y = np.sin(t)
    m = run_metrics(t, z, y, torque, 5.0, window_s=2.0)
    # the last 2 s: 100 samples at 5.0 and 100 at 5.5, and the one at the edge (t = 8.0)
    assert m["bit_speed_mean"] == pytest.approx((101 * 5.0 + 100 * 5.5) / 201)
    assert m["bit_speed_error"] == pytest.approx(m["bit_speed_mean"] / 5.0 - 1.0)
    assert m["settle_s"] is None  # it ends 10 % off
    assert m["stuck_s"] == pytest.approx(1.0, abs=0.011)
    assert m["peak_surface_torque"] == 12_000.0
    assert m["window_s"] == 2.0
    assert set(run_metrics(t, z, y, torque, None)) == set(summarize(t, z, y))
    assert "settle_s" not in run_metrics(t, z, y, torque, 0.0)


def test_sensing_summary_reads_the_services_statistics():
    from hil.evaluation.metrics import sensing_summary

    clock = {"replies": 3, "offset_estimate_s": 1.25, "method": "two_way", "reliable": True}
    got = sensing_summary({"sensing": "fused", "tool_clock": clock}, {"mwd_profile": "mud_pulse"})
    assert got == {
        "sensing": "fused",
        "mwd_profile": "mud_pulse",
        "mwd_clock_offset_estimate_s": 1.25,
        "mwd_clock_method": "two_way",
        "mwd_clock_reliable": True,
    }
    # no reply and no accepted sample: no MWD data, so no estimate, whatever the filter says
    silent = sensing_summary({"tool_clock": {**clock, "replies": 0}, "accepted": 0}, {})
    assert silent["mwd_clock_offset_estimate_s"] is None and silent["sensing"] is None
    assert silent["mwd_clock_reliable"] is None
    heard = sensing_summary({"tool_clock": {**clock, "replies": 0}, "accepted": 5}, {})
    assert heard["mwd_clock_offset_estimate_s"] == 1.25
    assert sensing_summary({}, {})["mwd_clock_method"] is None


def test_the_window_edges():
    from hil.evaluation.metrics import in_window, trailing_window

    t = np.array([0.0, 1.0, 2.0, 4.0])
    assert trailing_window(t, None) == 2.0  # half of 4 s
    assert trailing_window(t, 4.0) == 4.0  # the whole run is allowed
    for bad in (0.0, -1.0, 4.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="window"):
            trailing_window(t, bad)
    with pytest.raises(ValueError, match="empty"):
        trailing_window(np.array([]), None)
    assert in_window(t, 2.0).tolist() == [False, False, True, True]
    # within 10 us of the edge is in; 20 us outside is out
    assert in_window(np.array([1.99999, 4.0]), 2.0).tolist() == [True, True]
    assert in_window(np.array([1.99998, 4.0]), 2.0).tolist() == [False, True]


def test_tracking_counts_stuck_time_by_sample_spacing_and_settling_from_the_start():
    t = np.array([10.0, 10.5, 11.0, 12.0, 14.0])  # uneven, not from 0
    z = np.array([0.0, 0.1, 3.0, 5.0, 5.0])
    m = tracking(t, z, np.array([1.0, -2.0, 0.0, 0.0, 0.0]), 5.0, window_s=2.0)
    # stuck: the samples at 10.0 (its spacing 0) and 10.5 (0.5 s): |z| <= 0.1 inclusive
    assert m["stuck_s"] == pytest.approx(0.5)
    assert m["settle_s"] == pytest.approx(2.0)  # from the first sample to the first good one
    assert m["peak_surface_torque"] == 2.0
    assert m["bit_speed_error"] == pytest.approx(0.0)
    assert tracking(t, np.full(5, 5.2), np.zeros(5), 5.0)["settle_s"] == 0.0  # within 5 %
    assert tracking(t, np.full(5, 5.3), np.zeros(5), 5.0)["settle_s"] is None


def test_a_run_that_follows_the_drillers_change_is_on_its_request():
    # 10 rad/s, then the driller asks 6 at 40 s and the bit follows 2 s later
    t = np.arange(0.0, 100.0, 0.01)
    z = np.where(t < 42.0, 10.0, 6.0)
    request = request_in_force(t, np.array([0.0, 40.0]), np.array([10.0, 6.0]), 10.0)
    m = tracking(t, z, np.zeros_like(t), request)
    assert m["bit_speed_error"] == pytest.approx(0.0, abs=1e-12)  # the window is 50-100 s
    assert m["settle_s"] == pytest.approx(42.0, abs=0.011)  # outside 6 +- 5 % until 42 s
    # judged against the first request, the same run is 40 % slow and never settled
    assert tracking(t, z, np.zeros_like(t), 10.0)["bit_speed_error"] == pytest.approx(-0.4)


def test_the_error_is_against_the_time_weighted_request_of_the_window():
    t = np.arange(0.0, 100.0, 0.01)
    request = np.where(t < 75.0, 4.0, 8.0)  # the window (50-100 s): half at 4, half at 8
    m = tracking(t, np.full_like(t, 6.0), np.zeros_like(t), request)
    assert m["bit_speed_error"] == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(ValueError, match="requested"):
        tracking(t, t, t, np.where(t < 50.0, 4.0, 0.0))


def test_the_request_in_force_holds_each_value_until_the_next():
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 3.0])
    held = request_in_force(t, np.array([1.0, 2.0]), np.array([7.0, 9.0]), 5.0)
    assert held.tolist() == [5.0, 5.0, 7.0, 7.0, 9.0, 9.0]
    assert request_in_force(t, np.zeros(0), np.zeros(0), 5.0).tolist() == [5.0] * 6


def test_an_empty_run_or_a_window_longer_than_the_run_is_refused():
    with pytest.raises(ValueError, match=r"^cannot summarise an empty run$"):
        summarize(np.zeros(0), np.zeros(0), np.zeros(0))
    t = np.arange(10.0, 20.0, 0.01)  # 10 s long, starting at 10 s
    with pytest.raises(ValueError):
        summarize(t, np.ones_like(t), np.zeros_like(t), window_s=15.0)


def test_a_slow_bit_has_a_severity_and_one_percent_stuck_is_stick_slip():
    t = np.arange(0.0, 2.0, 0.01)  # the last half: 100 samples
    z = np.full_like(t, 0.5)
    z[-1] = 0.0  # one sample of the window stuck: exactly 1 %
    m = summarize(t, z, np.zeros_like(t))
    assert m["stick_fraction"] == pytest.approx(0.01)
    assert m["stick_slip"] is True
    assert m["ssi"] == pytest.approx(0.5 / (2.0 * np.mean(z[t >= 1.0])))


def test_a_request_below_1_rad_s_is_still_a_request():
    t = np.arange(0.0, 10.0, 0.01)
    z = np.full_like(t, 0.5)
    assert tracking(t, z, np.zeros_like(t), 0.5)["bit_speed_error"] == pytest.approx(0.0)
    assert run_metrics(t, z, np.zeros_like(t), np.zeros_like(t), 0.5)["settle_s"] == 0.0
