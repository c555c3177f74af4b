"""The travelling-wave stepper of (3)-(5) and (9): stick phase, steady state, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_emulator.disturbance import bounded_disturbance
from plant_emulator.friction import sliding_bit_torque, steady_bit_speed
from plant_emulator.stepper import DrillstringStepper, StepGrid


def _open_loop(well, omega0, duration, **kwargs):
    stepper = DrillstringStepper(well, omega0, **kwargs)
    n = math.ceil(duration / stepper.grid.step)
    return stepper, stepper.run(np.full(n, omega0))


def test_grid_puts_both_delays_on_whole_steps(well):
    tau = well.constants().tau
    grid = StepGrid.for_delay(tau, 1e-3)
    assert grid.step <= 1e-3
    assert grid.steps_per_round_trip % 2 == 0
    assert grid.steps_per_delay * grid.step == pytest.approx(tau, rel=1e-12)


@pytest.mark.parametrize("omega0", [25.0, 40.0, 60.0])
def test_converged_open_loop_sits_on_the_friction_balance(well, omega0):
    _stepper, rows = _open_loop(well, omega0, 60.0)
    z = rows[:, 0]
    assert np.ptp(z[-2000:]) < 1e-4, "run has not converged"
    z_star = steady_bit_speed(well, omega0)
    assert abs(z[-1] - z_star) < 1e-3
    # the balance of the issue: T(z*) = c_a (Omega0 - z*)
    assert float(sliding_bit_torque(well, z_star)) == pytest.approx(
        well.top_damping_n_m_s * (omega0 - z_star), rel=1e-9
    )
    assert not rows[-1, 7]


def test_stick_phase_is_exact(well):
    _, rows = _open_loop(well, 10.0, 30.0)
    z, tob, stuck = rows[:, 0], rows[:, 1], rows[:, 7] > 0.5
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    assert stuck.mean() > 0.3, "Omega0 = 10 rad/s must stick-slip in open loop"
    assert np.all(z[stuck] == 0.0)
    assert np.all(np.abs(tob[stuck]) <= static + 1e-9)
    assert np.all(z >= 0.0), "the bit never turns backwards at this setpoint"
    # no chattering: each stick phase is one contiguous run of many samples
    transitions = np.count_nonzero(np.diff(stuck.astype(int)) != 0)
    sticks = np.count_nonzero(np.diff(stuck.astype(int)) == 1)
    assert sticks >= 5
    assert transitions <= 2 * sticks + 1
    runs = np.diff(np.flatnonzero(np.diff(stuck.astype(int)) != 0))
    assert runs.min() > 100


def test_torque_reaches_static_friction_before_breakaway(well):
    _, rows = _open_loop(well, 10.0, 20.0)
    stuck = rows[:, 7] > 0.5
    breakaway = np.flatnonzero(stuck[:-1] & ~stuck[1:])
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    assert breakaway.size >= 3
    for i in breakaway:
        assert rows[i, 1] == pytest.approx(static, rel=2e-3)


def test_surface_signals_are_consistent_at_rest_and_in_steady_state(well):
    omega0 = 40.0
    stepper, _rows = _open_loop(well, omega0, 60.0)
    sample = stepper.sample()
    # steady: the string turns rigidly at z*, the top drive transmits c_a (Omega0 - z*)
    assert sample.surface_speed == pytest.approx(sample.bit_speed, abs=1e-4)
    assert sample.surface_torque == pytest.approx(sample.torque_on_bit, rel=1e-4)
    assert sample.top_drive_speed == omega0


def test_axial_model_rests_at_its_equilibrium_without_torque_change(well):
    _, rows = _open_loop(well, 40.0, 60.0)
    y_eq = -well.axial_damping_kg_s * well.rate_of_penetration_m_s / well.axial_stiffness_kg_s2
    # the engagement kick decays (damping ratio ~0.03) while T(t) - T(t - 2 tau) -> 0
    assert abs(rows[-1, 2] - y_eq) < 0.05 * np.ptp(rows[:, 2])


def test_nan_inputs_are_refused(well):
    stepper = DrillstringStepper(well, 10.0)
    with pytest.raises(ValueError, match="top_drive_speed"):
        stepper.step(float("nan"))
    with pytest.raises(ValueError, match="disturbance"):
        stepper.step(10.0, float("inf"))
    with pytest.raises(ValueError, match="finite"):
        stepper.run(np.array([10.0, np.nan]))
    with pytest.raises(ValueError, match="omega0"):
        DrillstringStepper(well, float("nan"))
    assert stepper.step_index == 0


def test_single_steps_equal_the_batch_run(well):
    a = DrillstringStepper(well, 10.0)
    b = DrillstringStepper(well, 10.0)
    omega = 10.0 + np.sin(np.arange(3000) * 0.01)
    batch = b.run(omega)
    for i, w in enumerate(omega):
        s = a.step(w)
        assert s.bit_speed == batch[i, 0]
        assert s.torque_on_bit == batch[i, 1]
    assert a.t == pytest.approx(3000 * a.grid.step)


def test_disturbance_is_bounded_and_reproducible():
    a = bounded_disturbance(20000, 1e-3, 0.8, seed=3)
    b = bounded_disturbance(20000, 1e-3, 0.8, seed=3)
    c = bounded_disturbance(20000, 1e-3, 0.8, seed=4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.max(np.abs(a)) <= 0.8
    assert np.max(np.abs(a)) > 0.6
    with pytest.raises(ValueError):
        bounded_disturbance(10, 1e-3, float("nan"), seed=0)


def test_disturbance_enters_equation_3_additively(well):
    """z' - Upsilon z'(t - 2 tau) minus the rest of (3) recovers omega on sliding samples."""
    from plant_emulator import kernel

    omega0 = 40.0
    stepper = DrillstringStepper(well, omega0)
    n = 4 * stepper.grid.steps_per_round_trip
    dist = bounded_disturbance(n, stepper.grid.step, 0.8, seed=1)
    rows = stepper.run(np.full(n, omega0), dist)
    c = well.constants()
    N = stepper.grid.steps_per_round_trip
    zdot, z, tob = rows[:, kernel.O_ZDOT], rows[:, kernel.O_Z], rows[:, kernel.O_TOB]
    ib = well.bha_inertia_kg_m2
    i = np.arange(N, n)
    lhs = zdot[i] - c.upsilon * zdot[i - N]
    rhs = (
        -c.psi * z[i]
        - c.upsilon * c.psi * z[i - N]
        - tob[i] / ib
        + c.upsilon * tob[i - N] / ib
        + c.pi * omega0
    )
    assert np.max(np.abs(lhs - rhs - dist[i])) < 1e-9


# --- the integrators, step by step, against solutions worked out independently ------------


def _kernel_parameters(well, step: float) -> np.ndarray:
    from plant_emulator import kernel
    from plant_emulator.stepper import pack_parameters

    p = pack_parameters(well, DrillstringStepper(well, 10.0).grid)
    p[kernel.P_H] = step
    return p


def _axial_exact(well, y0, v0, f0, f1, h):
    """(9) with f linear over [0, h], solved with scipy to 1e-13."""
    from scipy.integrate import solve_ivp

    m, c, k, rop = (
        well.axial_mass_kg,
        well.axial_damping_kg_s,
        well.axial_stiffness_kg_s2,
        well.rate_of_penetration_m_s,
    )

    def rhs(t, s):
        f = f0 + (f1 - f0) * t / h
        return [s[1], (f - c * (s[1] + rop) - k * s[0]) / m]

    sol = solve_ivp(rhs, (0.0, h), [y0, v0], method="DOP853", rtol=1e-13, atol=1e-16)
    return sol.y[0, -1], sol.y[1, -1]


def test_the_axial_step_is_fourth_order_rk4_of_equation_9(well):
    """One step's error against the exact solution falls 32-fold when h halves (local
    error h^5), and is far below the state's own size."""
    from plant_emulator import kernel

    omega_n = math.sqrt(well.axial_stiffness_kg_s2 / well.axial_mass_kg)
    y0, v0, f0, slope = 1e-3, -2e-3, 400.0, 2e4  # the force rises at 20 kN/s
    errors = []
    for h in (0.2 / omega_n, 0.1 / omega_n):
        f1 = f0 + slope * h
        y1, v1 = kernel._axial_step(_kernel_parameters(well, h), y0, v0, f0, f1)
        ye, ve = _axial_exact(well, y0, v0, f0, f1, h)
        errors.append((abs(y1 - ye), abs(v1 - ve), abs(ye - y0), abs(ve - v0)))
    (ey, ev, dy, dv), (fy, fv, _, _) = errors
    assert ey < 1e-3 * dy and ev < 1e-3 * dv  # a step's error against its own change
    assert 20.0 < ey / fy < 50.0 and 20.0 < ev / fv < 50.0


def _sliding_exact(p, z0, b0, b1, e0, e1, direction):
    from scipy.integrate import solve_ivp

    from plant_emulator import kernel

    h = p[kernel.P_H]

    def rhs(t, z):
        s = t / h
        b, e = b0 + (b1 - b0) * s, e0 + (e1 - e0) * s
        return [kernel._zdot(p, z[0], b, e, direction)]

    return solve_ivp(rhs, (0.0, h), [z0], method="DOP853", rtol=1e-13, atol=1e-14).y[0, -1]


def test_the_sliding_bit_step_is_fourth_order_and_the_cached_slope_changes_nothing(well):
    """(3) while sliding, b and e linear over the step: the piece's error falls 32-fold as
    h halves; the whole step with its first slope given is the same number to the bit."""
    from plant_emulator import kernel

    z0, b0, b1, e0, e1 = 6.0, 9.0, 9.6, 0.4, -0.3
    errors = []
    for h in (0.02, 0.01):
        p = _kernel_parameters(well, h)
        z1 = kernel._rk4_piece(p, z0, b0, b1, e0, e1, 0.0, 1.0, 1.0)
        errors.append(abs(z1 - _sliding_exact(p, z0, b0, b1, e0, e1, 1.0)))
        k1 = kernel._zdot(p, z0, b0, e0, 1.0)
        assert kernel._rk4_step(p, z0, k1, b0, b1, e0, e1, 1.0) == z1
    assert errors[0] < 1e-6
    assert 20.0 < errors[0] / errors[1] < 50.0


def test_a_breakaway_whose_slide_would_run_backwards_stays_stuck_at_rest(well):
    """The guard of the breakaway: a drive past static friction whose slide over the rest
    of the step ends at or behind zero leaves the bit stuck, at exactly zero speed (here
    forced by a psi too small for the drive, so that the slope at breakaway is negative)."""
    from plant_emulator import kernel

    p = _kernel_parameters(well, 0.01)
    static = p[kernel.P_WR] * p[kernel.P_MUS]
    b = 1.01 * static / (2.0 * p[kernel.P_Z])
    assert kernel._from_rest(p, 0.0, 0.0, 2.0 * p[kernel.P_Z] * b, b, b, 0.0, 0.0)[1] == 0.0
    p[kernel.P_PSI] *= 0.5
    assert kernel._from_rest(p, 0.0, 0.0, 2.0 * p[kernel.P_Z] * b, b, b, 0.0, 0.0) == (0.0, 1.0)


def test_a_bit_driven_hard_backwards_reverses_through_zero(well):
    """20 rad/s, then the drive at -50 rad/s: the bit slows, passes through zero with a
    drive far beyond static friction and turns backwards without sticking there."""
    stepper = DrillstringStepper(well, 20.0)
    n = math.ceil(8.0 / stepper.grid.step)
    omega = np.where(np.arange(n) * stepper.grid.step < 4.0, 20.0, -50.0)
    rows = stepper.run(omega)
    z, stuck = rows[:, 0], rows[:, 7] > 0.5
    assert np.all(np.isfinite(rows)) and z[-1] < -20.0
    crossing = np.flatnonzero((z[:-1] > 0.0) & (z[1:] < 0.0))
    assert crossing.size >= 1 and not stuck[crossing[0] : crossing[0] + 2].any()
