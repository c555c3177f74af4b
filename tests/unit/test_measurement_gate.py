"""The MWD gate's jump check: a change of bit speed that needs more than the configured
bit acceleration (plus a 0.5 rad/s noise margin) is refused; the bound grows with the
time between samples, so a refused glitch never locks the stream out."""

from __future__ import annotations

import pytest

from controller.safety import MeasurementGate, SafetySettings

MS = 1_000_000


def gate(limit=1000.0):
    return MeasurementGate(SafetySettings(mwd_max_bit_acceleration_rad_s2=limit), 10**9)


def offer(g, t_ms, z):
    reason = g.refusal(t_ms * MS, z, t_ms * MS, 0)
    if reason is None:
        g.accept(t_ms * MS, t_ms * MS, z)
    else:
        g.reject(reason)
    return reason


def test_the_bound_is_acceleration_times_interval_plus_the_margin():
    g = gate()
    assert offer(g, 0, 8.0) is None
    # 5 ms at 1000 rad/s^2 is 5 rad/s, plus 0.5: 13.4 passes, 13.6 does not
    assert offer(g, 5, 13.6) == "implausible_jump"
    assert offer(g, 5, 13.4) is None
    assert offer(g, 10, 13.4 - 5.4) is None
    assert offer(g, 15, 13.6) == "implausible_jump"


def test_a_glitch_is_refused_and_the_stream_goes_on():
    g = gate()
    for k in range(10):
        assert offer(g, 5 * k, 8.0) is None
    assert offer(g, 50, 0.0) == "implausible_jump"  # a stuck bit in one sample: a glitch
    assert offer(g, 55, 8.0) is None
    # a real stick: the bit slows at 136 rad/s^2 (12.1 kN m over 89 kg m^2): all accepted
    z, t = 8.0, 55
    while z > 0.0:
        t, z = t + 5, max(z - 136.0 * 0.005, 0.0)
        assert offer(g, t, z) is None


def test_after_a_gap_the_bound_is_wide_and_reordered_samples_count_their_distance():
    g = gate()
    assert offer(g, 0, 8.0) is None
    assert offer(g, 100, 90.0) is None  # 100 ms: up to 100.5 rad/s of change
    assert offer(g, 95, 8.0) == "implausible_jump"  # 5 ms from the last accepted one
    assert g.rejected["implausible_jump"] == 1


def test_zero_disables_the_check_and_the_range_is_checked():
    g = gate(0.0)
    assert offer(g, 0, 8.0) is None and offer(g, 1, 200.0) is None
    with pytest.raises(ValueError, match="mwd_max_bit_acceleration_rad_s2"):
        SafetySettings(mwd_max_bit_acceleration_rad_s2=-1.0)
