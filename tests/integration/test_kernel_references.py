"""The compiled kernel against references that do not share its code: scipy's solve_ivp of
the axial model (9) driven by the kernel's own torque on bit, hand derivations of the
travelling waves (the first break-away from rest, the surface's instant and delayed
response), the model's odd symmetry (reverse rotation), and the friction balance of a
well other than the paper's (Stribeck velocity 2 rad/s, a longer string)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from plant_emulator.stepper import DrillstringStepper
from rigkit.well import default_well

Z, TOB, Y, SURF_SPEED, SURF_TORQUE, OMEGA, ZDOT, STUCK = range(8)


def _forward_torque(well, z):
    """T(z) of (4)-(5) for a bit sliding forwards, written out here."""
    mu = well.mu_coulomb + (well.mu_static - well.mu_coulomb) * math.exp(
        -well.stribeck_decay * abs(z) / well.stribeck_velocity_rad_s
    )
    return well.bit_viscous_damping_n_m_s * z + well.weight_on_bit_n * well.bit_radius_m * mu


def _run(well, omega0, commands, disturbance=None):
    stepper = DrillstringStepper(well, omega0)
    rows = stepper.run(np.asarray(commands, float), disturbance)
    t = np.arange(1, len(commands) + 1) * stepper.grid.step
    return stepper, t, rows


@pytest.mark.slow
def test_the_axial_model_matches_solve_ivp_driven_by_the_kernel_torque():
    """(9): m0 y'' + c0 (y' + ROP) + k0 y = f, f = -mu1 (T(t) - T(t - 2 tau)), from its
    rest y = -c0 ROP / k0, with the kernel's torque on bit at its grid points (T = 0
    before engagement, T(0) the sliding torque (4)-(5) at 10 rad/s) and f linear between
    them, as the model takes it; scipy's DOP853 at tight tolerances is the reference."""
    well = default_well()
    stepper, t, rows = _run(well, 10.0, np.full(20_000, 10.0))
    h, n = stepper.grid.step, stepper.grid.steps_per_round_trip
    t0 = _forward_torque(well, 10.0)
    torque = np.concatenate([np.zeros(n), [t0], rows[:, TOB]])  # steps -n .. len(t)
    mu1 = well.bit_geometry_per_m
    force = -mu1 * (torque[n:] - torque[:-n])  # at steps 0 .. len(t)
    grid = np.arange(len(t) + 1) * h
    m0, c0, k0 = well.axial_mass_kg, well.axial_damping_kg_s, well.axial_stiffness_kg_s2
    rop = well.rate_of_penetration_m_s

    def rhs(s, x):
        return [x[1], (np.interp(s, grid, force) - c0 * (x[1] + rop) - k0 * x[0]) / m0]

    ref = solve_ivp(
        rhs,
        (0.0, t[-1]),
        [-c0 * rop / k0, 0.0],
        t_eval=t,
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        max_step=h / 2,
    )
    assert np.ptp(ref.y[0]) > 1.0  # the bit bounces: there is something to compare
    assert np.mean(rows[:, STUCK] > 0.5) > 0.3  # and it stick-slips
    # measured: 3.2e-8 m over a 4.7 m swing
    assert np.max(np.abs(rows[:, Y] - ref.y[0])) <= 2e-7


def test_from_rest_the_bit_breaks_away_when_the_first_wave_reaches_static_friction():
    """At rest, a top drive ramping at a rad/s^2: the down-going wave at the bit is
    b(t) = c a (t - tau) for tau < t < 3 tau (nothing reflected yet), the string torque
    2 Z b, so break-away at t_b = tau + W R mu_s / (2 Z c a)."""
    well = default_well()
    c = well.constants()
    a = 60.0
    stepper = DrillstringStepper(well, 0.0)
    n = round(3 * c.tau / stepper.grid.step)
    t = np.arange(1, n + 1) * stepper.grid.step
    rows = stepper.run(a * t)
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    t_break = c.tau + static / (2.0 * c.impedance * c.top_transmission * a)
    assert t_break < 3 * c.tau
    moving = rows[:, Z] > 0.0
    first = t[np.argmax(moving)]
    assert np.all(rows[t < t_break - stepper.grid.step, Z] == 0.0)
    assert first == pytest.approx(t_break, abs=stepper.grid.step)
    stuck = rows[t < t_break - stepper.grid.step, TOB]
    # the torque on the stuck bit is the string's, 2 Z b: zero until tau, then the ramp
    t_stuck = t[t < t_break - stepper.grid.step]
    expected = 2.0 * c.impedance * c.top_transmission * a * np.maximum(t_stuck - c.tau, 0.0)
    assert np.max(np.abs(stuck - expected)) <= 1e-6 * static


def test_the_surface_answers_the_drive_at_once_and_the_bit_two_tau_later():
    """A step of the drive to 10 rad/s with the string at rest: the string top moves at
    once at c 10 (c = c_a / (c_a + Z)), the surface torque c_a (10 - c 10); the bit's
    reflection (a stuck bit reflects the wave whole) arrives at 2 tau."""
    well = default_well()
    c = well.constants()
    stepper = DrillstringStepper(well, 0.0)
    n = round(2.5 * c.tau / stepper.grid.step)
    t = np.arange(1, n + 1) * stepper.grid.step
    rows = stepper.run(np.full(n, 10.0))
    ct = c.top_transmission
    assert ct == pytest.approx(
        well.top_damping_n_m_s / (well.top_damping_n_m_s + c.impedance), rel=1e-12
    )
    early = t < 2 * c.tau - stepper.grid.step
    assert np.allclose(rows[early, SURF_SPEED], ct * 10.0, rtol=1e-12)
    assert np.allclose(rows[early, SURF_TORQUE], well.top_damping_n_m_s * (10.0 - ct * 10.0))
    late = t > 2 * c.tau + stepper.grid.step
    assert np.all(np.abs(rows[late, SURF_SPEED] - ct * 10.0) > 1e-3)
    changed = t[np.argmax(np.abs(rows[:, SURF_SPEED] - ct * 10.0) > 1e-9)]
    assert changed == pytest.approx(2 * c.tau, abs=1.5 * stepper.grid.step)


def test_reverse_rotation_is_the_mirror_image():
    """Friction is odd and the rest linear: z(-Omega) = -z(Omega), T alike, and the axial
    variable mirrored about its rest."""
    well = default_well()
    _, _, forward = _run(well, 10.0, np.full(15_000, 10.0))
    _, _, reverse = _run(well, -10.0, np.full(15_000, -10.0))
    assert np.mean(forward[:, STUCK] > 0.5) > 0.3  # through stick phases and break-aways
    assert np.allclose(reverse[:, Z], -forward[:, Z], rtol=0, atol=1e-9)
    assert np.allclose(reverse[:, TOB], -forward[:, TOB], rtol=0, atol=1e-6)
    rest = -well.axial_damping_kg_s * well.rate_of_penetration_m_s / well.axial_stiffness_kg_s2
    assert np.allclose(reverse[:, Y] - rest, -(forward[:, Y] - rest), rtol=0, atol=1e-12)
    assert np.all(reverse[:, Z] <= 0.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_disturbance_on_a_stuck_bit_breaks_it_away_in_its_own_direction(sign):
    """At rest with the drive still: the string torque is I_B e, e the disturbance; past
    static friction the bit moves the disturbance's way."""
    well = default_well()
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    kick = sign * 2.0 * static / well.bha_inertia_kg_m2
    disturbance = np.zeros(400)
    disturbance[10:20] = kick
    _, _, rows = _run(well, 0.0, np.zeros(400), disturbance)
    assert np.all(rows[:9, Z] == 0.0)
    moved = rows[np.flatnonzero(rows[:, Z] != 0.0)[0], Z]
    assert math.copysign(1.0, moved) == sign


def _friction_balance(well, omega0):
    """c_a (Omega0 - z) = c_b z + W R (mu_c + (mu_s - mu_c) exp(-gamma z / v_f)), z > 0."""

    def balance(z):
        return well.top_damping_n_m_s * (omega0 - z) - _forward_torque(well, z)

    return brentq(balance, 1e-9, omega0)


def test_another_well_converges_on_its_own_friction_balance():
    well = dataclasses.replace(
        default_well(), stribeck_velocity_rad_s=2.0, length_m=1.2 * default_well().length_m
    )
    assert well.constants().tau == pytest.approx(1.2 * default_well().constants().tau)
    omega0 = 20.0  # slow enough for the Stribeck term to matter, fast enough to slide
    stepper = DrillstringStepper(well, omega0)
    n = math.ceil(90.0 / stepper.grid.step)
    rows = stepper.run(np.full(n, omega0))
    z = rows[:, Z]
    assert np.ptp(z[-2000:]) < 1e-6
    assert z[-1] == pytest.approx(_friction_balance(well, omega0), abs=1e-6)
    # gamma z / v_f, not gamma z v_f: that well (v_f = 0.5) would sit 1.5e-3 rad/s higher
    swapped = dataclasses.replace(well, stribeck_velocity_rad_s=0.5)
    assert abs(z[-1] - _friction_balance(swapped, omega0)) > 1e-3


def test_the_sliding_bit_after_break_away_follows_its_own_ode():
    """From rest with the drive ramping at a: the bit breaks away at t_b (above), then
    I_B z' = Z (2 b - z) - T(z), b(t) = c a (t - tau) still (no reflection back before
    t_b + 2 tau), T of (4)-(5) sliding forwards: scipy integrates it from z(t_b) = 0."""
    well = default_well()
    c = well.constants()
    a = 60.0
    stepper = DrillstringStepper(well, 0.0)
    h = stepper.grid.step
    n = round(3 * c.tau / h) - 2
    t = np.arange(1, n + 1) * h
    rows = stepper.run(a * t)
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    t_break = c.tau + static / (2.0 * c.impedance * c.top_transmission * a)
    ib = well.bha_inertia_kg_m2

    def rhs(s, z):
        b = c.top_transmission * a * (s - c.tau)
        mu = well.mu_coulomb + (well.mu_static - well.mu_coulomb) * math.exp(
            -well.stribeck_decay * abs(z[0]) / well.stribeck_velocity_rad_s
        )
        torque = (
            well.bit_viscous_damping_n_m_s * z[0] + well.weight_on_bit_n * well.bit_radius_m * mu
        )
        return [(c.impedance * (2.0 * b - z[0]) - torque) / ib]

    after = t > t_break + h
    ref = solve_ivp(
        rhs, (t_break, t[-1]), [0.0], t_eval=t[after], method="DOP853", rtol=1e-12, atol=1e-12
    )
    swing = np.ptp(ref.y[0])
    assert swing > 1.0  # it slides well away from rest within the interval
    # measured: 2.9e-9 of the 25 rad/s swing (RK4 on the model's grid)
    assert np.max(np.abs(rows[after, Z] - ref.y[0])) <= 1e-8 * swing


def test_a_slow_engagement_starts_sliding_forwards():
    """Engaged at 0.5 rad/s: the bit's first torque is the forward sliding torque (4)-(5)
    at 0.5, and it decelerates from there (the string carries half the speed each way)."""
    well = default_well()
    stepper = DrillstringStepper(well, 0.5)
    assert stepper.sample().torque_on_bit == pytest.approx(_forward_torque(well, 0.5), rel=1e-12)
    rows = stepper.run(np.full(5, 0.5))
    assert np.all(rows[:, TOB] > 0.0) and rows[0, Z] < 0.5
