"""The surface observer on wave signals built by hand (sec. 2): a down-going wave psi'
and a bit speed z chosen freely, the up-going wave at the top phi'(t) = z(t - tau) -
psi'(t - 2 tau), the surface speed v = phi' + psi' and torque S = zeta (psi' - phi').
The observer must give back z(t - tau), on irregular sampling, through its low-pass, and
say which instant it describes."""

from __future__ import annotations

import math
import random

import pytest

from controller.delay_line import INTERPOLATED
from controller.observer import SurfaceObserver

ZETA = 300.0
TAU = 0.37
MS = 1_000_000
TAU_NS = round(TAU * 1e9)


def _psi(t_s: float) -> float:
    return 4.0 + 5.0 * t_s  # a ramp: linear interpolation between samples is exact on it


def _z(t_s: float) -> float:
    return 8.0 + 2.0 * math.sin(3.0 * t_s)


def _surface(t_ns: int, z=_z, psi=_psi, tau_ns: int = TAU_NS) -> tuple[float, float]:
    t = t_ns * 1e-9
    tau = tau_ns * 1e-9
    up = z(t - tau) - psi(t - 2 * tau)
    down = psi(t)
    return up + down, ZETA * (down - up)


def _observer(smoothing_s: float = 0.0, tau_s: float = TAU, **kw) -> SurfaceObserver:
    return SurfaceObserver(ZETA, tau_s, window_s=0.01, horizon_s=5.0, smoothing_s=smoothing_s, **kw)


def _feed(observer, times_ns, **signals):
    for t in times_ns:
        observer.push(t, *_surface(t, **signals))


def test_irregularly_sampled_surface_signals_give_the_bit_speed_one_delay_ago():
    rng = random.Random(3)
    times, t = [], 0
    while t < 3_000 * MS:
        times.append(t)
        t += rng.randint(1 * MS, 9 * MS)  # 1 to 9 ms apart
    observer = _observer()
    _feed(observer, times)
    for t_bit in (1.0, 1.5, 2.0, 2.5):
        value = observer.evaluate(round(t_bit * 1e9))
        assert value.kind == INTERPOLATED
        assert value.z == pytest.approx(_z(t_bit), abs=1e-3)  # the fit over a 10 ms window
        assert value.zdot == pytest.approx(6.0 * math.cos(3.0 * t_bit), abs=0.05)


def test_the_first_bit_instant_is_observed_once_the_history_reaches_two_tau():
    observer = _observer()
    start = 10 * MS
    observer.push(start, *_surface(start))
    assert observer.newest_ns is None
    at = start + 2 * TAU_NS  # exactly 2 tau later: the first sample is psi'(t - 2 tau)
    observer.push(at, *_surface(at))
    assert observer.newest_ns == at - TAU_NS


def test_a_string_without_delay_turns_its_bit_with_its_top():
    observer = _observer(tau_s=0.0)
    for k in range(50):
        observer.push(k * MS, 7.0 + 0.01 * k, 120.0)
    assert observer.newest_ns == 49 * MS
    assert observer.line.evaluate(49 * MS).z == pytest.approx(7.49, abs=1e-6)


def test_a_repeated_or_older_sample_is_ignored():
    observer = _observer()
    times = list(range(0, 2_000 * MS, 5 * MS))
    for t in times:
        observer.push(t, *_surface(t))
        if t == 500 * MS:
            observer.push(t, 50.0, -9_000.0)  # the same instant again, wildly different
            observer.push(t - 2 * MS, 50.0, -9_000.0)  # and an older one
    bit = 500 * MS + 2 * TAU_NS - TAU_NS  # where the repeated sample would have shown
    assert observer.evaluate(bit).z == pytest.approx(_z(bit * 1e-9), abs=2e-3)


def test_the_low_pass_lags_a_step_by_its_time_constant_and_files_it_back_by_as_much():
    smoothing = 0.05
    step_at = 1.0  # the bit steps from 8 to 9 rad/s at 1 s

    def z(t):
        return 8.0 if t < step_at else 9.0

    observer = _observer(smoothing_s=smoothing)
    _feed(observer, range(0, 3_000 * MS, MS), z=z)
    for after in (0.02, 0.05, 0.1, 0.2):
        filed = round((step_at + after - smoothing) * 1e9)  # bit instant less the lag
        expected = 9.0 - math.exp(-after / smoothing)  # backward Euler: 1 % of the step
        assert observer.evaluate(filed).z == pytest.approx(expected, abs=0.015), after
    assert observer.evaluate(round(0.5e9)).z == pytest.approx(8.0, abs=1e-9)


def test_without_smoothing_there_is_no_lag():
    observer = SurfaceObserver(ZETA, TAU, window_s=0.01, horizon_s=5.0)  # the default
    _feed(observer, range(0, 3_000 * MS, MS), z=lambda t: 8.0 if t < 1.0 else 9.0)
    assert observer.evaluate(round(1.02e9)).z == pytest.approx(9.0, abs=1e-9)
    assert observer.evaluate(round(0.98e9)).z == pytest.approx(8.0, abs=1e-9)


def test_a_query_past_the_newest_instant_answers_for_the_newest_and_says_so():
    observer = _observer()
    _feed(observer, range(0, 2_000 * MS, 5 * MS))
    newest = observer.newest_ns
    assert newest == 1_995 * MS - TAU_NS
    ahead = observer.evaluate(newest + 300 * MS)
    assert ahead.t_ns == newest and ahead.kind == INTERPOLATED
    assert ahead.z == pytest.approx(_z(newest * 1e-9), abs=2e-3)
    inside = observer.evaluate(newest - 300 * MS)
    assert inside.t_ns == newest - 300 * MS
