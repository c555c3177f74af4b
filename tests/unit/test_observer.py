"""The surface observer against the bit speed it cannot see: in the plant emulator (wave
form of (3)) and in the reference PDE solver of (1)-(2), which has no delay equation."""

from __future__ import annotations

import numpy as np
import pytest

from controller.observer import SurfaceObserver
from plant_emulator.reference import simulate_distributed
from plant_emulator.stepper import DrillstringStepper
from rigkit.well import default_well

WELL = default_well()
C = WELL.constants()


def _observe(t, surface_speed, surface_torque, zeta, tau, smoothing_s=0.0):
    observer = SurfaceObserver(zeta, tau, 0.1, 60.0, smoothing_s=smoothing_s)
    for ti, v, s in zip(t, surface_speed, surface_torque, strict=True):
        observer.push(round(ti * 1e9), v, s)
    return observer


def _error(observer, t, bit_speed, start, end):
    """RMS of observed minus true z over [start, end] (bit time), relative to the mean."""
    times = np.arange(start, end, 0.005)
    observed = np.array([observer.line.evaluate(round(x * 1e9)).z for x in times])
    true = np.interp(times, t, bit_speed)
    return float(np.sqrt(np.mean((observed - true) ** 2)) / np.mean(true))


@pytest.fixture(scope="module")
def stick_slip():
    """The open loop at 10 rad/s: stuck half the time, the hardest signal there is."""
    stepper = DrillstringStepper(WELL, 10.0)
    rows = stepper.run(np.full(int(40.0 / stepper.grid.step), 10.0))
    t = np.arange(1, rows.shape[0] + 1) * stepper.grid.step
    return t, rows[:, 0], rows[:, 3], rows[:, 4]  # O_Z, O_SURF_SPEED, O_SURF_TORQUE


def test_the_observer_is_exact_in_the_wave_model(stick_slip):
    t, z, v, s = stick_slip
    observer = _observe(t, v, s, C.impedance, C.tau)
    assert _error(observer, t, z, 10.0, 39.0) < 0.005  # the 100 ms fit rounds the corners
    for k in (12_000, 23_456, 31_000):  # the samples themselves: exact
        bit_t = t[k] - C.tau
        value = observer.line.span(round(bit_t * 1e9) - 1, round(bit_t * 1e9) + 1)
        grid = round(C.tau / (t[1] - t[0]))
        assert value[2] == 1
        assert value[0] == pytest.approx(z[k - grid], abs=1e-6)
    assert np.mean(z[t > 10.0] <= 0.1) > 0.3  # and the bit does stick-slip


@pytest.mark.parametrize(("zeta_scale", "tau_scale"), [(1.1, 1), (0.9, 1), (1, 1.1), (1, 0.9)])
def test_misestimated_zeta_or_tau_err_in_transients_only(stick_slip, zeta_scale, tau_scale):
    """In stick-slip a 10 % error costs about 10 % RMS; on a steady string none (z = v)."""
    t, z, v, s = stick_slip
    observer = _observe(t, v, s, zeta_scale * C.impedance, tau_scale * C.tau)
    assert 0.02 < _error(observer, t, z, 10.0, 39.0) < 0.25
    steady = np.full(4000, 5.0)
    ts = np.arange(4000) * 0.005
    torque = np.full(4000, 7600.0)
    calm = _observe(ts, steady, torque, zeta_scale * C.impedance, tau_scale * C.tau)
    assert calm.evaluate(round(15.0 * 1e9)).z == pytest.approx(5.0, abs=1e-9)


def test_on_the_reference_pde_solver_the_observer_errs_by_under_1_percent():
    """The finite-difference string of (1)-(2): lumped, dispersive, no delay equation.
    Measured: 0.3 % RMS of the mean bit speed in stick-slip (400 segments)."""
    trace = simulate_distributed(WELL, 10.0, 30.0, segments=400)
    torque = WELL.top_damping_n_m_s * (10.0 - trace.surface_speed)
    every = max(1, int(0.001 / (trace.t[1] - trace.t[0])))
    sl = slice(0, None, every)
    observer = _observe(trace.t[sl], trace.surface_speed[sl], torque[sl], C.impedance, C.tau)
    assert _error(observer, trace.t, trace.bit_speed, 10.0, 29.0) < 0.01
