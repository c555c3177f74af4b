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
