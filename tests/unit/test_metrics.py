"""Drilling metrics against signals whose answers are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from hil.studies.metrics import SETTLE_BAND, summarize, tracking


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

    from hil.studies.metrics import summarize

    k = np.arange(4509)
    rng = np.random.default_rng(0)
    for offset_ns in rng.integers(1_000_000_000, 10_000_000_000, 200):
        edge = 4508 - int(np.sum((k * 1e-3) >= 4.508 - 2.254))  # the first kept sample, less one
        z = np.where(k == edge + 1, 0.05, 8.0)
        run = summarize(k * 1e-3, z, z)
        trace = summarize((offset_ns + k * 1_000_000) * 1e-9, z, z)
        assert trace["bit_speed_min"] == run["bit_speed_min"], offset_ns
