"""The law (26) and its derivative channel."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from controller.law import (
    PAPER_K0,
    PAPER_K1,
    DelayedFeedbackGains,
    backward_derivative,
    centered_derivative,
    delayed_feedback,
    top_drive_command,
)
from hil.studies.simulate import Scenario, simulate
from plant_emulator.stepper import DrillstringStepper


def test_paper_gains_and_formula():
    g = DelayedFeedbackGains()
    assert (g.k0, g.k1) == (PAPER_K0, PAPER_K1) == (-0.1264, 0.3984)
    assert delayed_feedback(g, 12.0, 3.0, 10.0) == pytest.approx(-0.1264 * 3.0 + 0.3984 * 2.0)
    assert top_drive_command(g, 10.0, 0.0, 10.0) == 10.0
    with pytest.raises(ValueError, match="k1"):
        DelayedFeedbackGains(0.0, float("nan"))


def test_centered_derivative_is_time_aligned_and_backward_is_not():
    w, h, t0 = 7.0, 1e-3, 0.3
    exact = w * math.cos(w * t0)
    c = centered_derivative(math.sin(w * (t0 - h)), math.sin(w * (t0 + h)), h)
    b = backward_derivative(math.sin(w * (t0 - h)), math.sin(w * t0), h)
    assert abs(c - exact) < 1e-4
    assert abs(b - exact) > 10 * abs(c - exact)
    # the backward difference is the derivative half a sample earlier
    assert b == pytest.approx(w * math.cos(w * (t0 - h / 2)), abs=1e-4)


def _stepwise_closed_loop(well, omega0, duration):
    """The plant stepped in Python, the command computed by controller.law each step."""
    gains = DelayedFeedbackGains()
    stepper = DrillstringStepper(well, omega0)
    h, m = stepper.grid.step, stepper.grid.steps_per_delay
    z_hist = deque([omega0] * (m + 2), maxlen=m + 2)  # z(t_k - (m+1) h) ... z(t_k)
    out = []
    for _ in range(math.ceil(duration / h)):
        # at t_{k+1}: z(t_{k+1} - tau) = z_hist[-m], its neighbours one sample either side
        z_lag = z_hist[-m]
        zdot = centered_derivative(z_hist[-m - 1], z_hist[-m + 1], h)
        sample = stepper.step(top_drive_command(gains, z_lag, zdot, omega0))
        z_hist.append(sample.bit_speed)
        out.append(sample.bit_speed)
    return np.array(out)


@pytest.mark.parametrize("omega0", [10.0, 40.0])
def test_compiled_loop_is_the_controller_law_sample_for_sample(well, omega0):
    duration = 5.0
    fast = simulate(well, Scenario(omega0=omega0, duration=duration, controller="paper"))
    slow = _stepwise_closed_loop(well, omega0, duration)
    assert np.max(np.abs(fast.bit_speed[1:] - slow)) < 1e-9


def test_centered_derivative_closed_loop_matches_the_exact_derivative(well):
    kw = dict(omega0=40.0, duration=30.0, controller="paper", disturbance=0.5, seed=2)
    exact = simulate(well, Scenario(derivative="exact", **kw))
    centered = simulate(well, Scenario(derivative="centered", **kw))
    gap = np.abs(exact.bit_speed - centered.bit_speed)
    assert np.max(gap) < 2e-3 * np.ptp(exact.bit_speed)  # the engagement kink
    assert np.max(gap[exact.t > 5.0]) < 1e-3


def test_a_derivative_one_sample_late_breaks_the_neutral_cancellation(well):
    """d - b K0 ~ 0 only if z' is taken at t - tau; one sample late the loop diverges."""
    kw = dict(omega0=40.0, duration=20.0, controller="paper", disturbance=0.1)
    late = simulate(well, Scenario(derivative="exact_late", **kw))
    aligned = simulate(well, Scenario(derivative="centered", **kw))
    tail = late.t > 15.0
    assert np.ptp(late.top_drive_speed[tail]) > 100.0
    assert np.ptp(aligned.top_drive_speed[tail]) < 1.0
