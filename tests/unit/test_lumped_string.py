"""The lumped torsional string (``string.model = "lumped"``): one mode, against an
independent integration of its equations, its stick phase, its loader rules and the top
drives and laws that run on it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hil.calibration.replay import run_well
from hil.calibration.synthetic import lab_rig_well
from plant_emulator.stepper import lumped_inertia
from rigkit.well import WellError, first_torsional_mode, load_well, well_toml


@pytest.fixture(scope="module")
def lab():
    return lab_rig_well()


def _stiffness(well):
    return well.shear_modulus_pa * well.polar_moment_m4 / well.length_m


def test_sliding_it_follows_its_equations_as_an_ode_solver_does(lab):
    """Fast enough that the bit never stops: theta' = Omega - k theta / c_a - z,
    I_eq z' = k theta - T(z), from the engagement (theta = 0, z = Omega0)."""
    omega0 = 40.0
    k, ca, ieq = _stiffness(lab), lab.top_damping_n_m_s, lumped_inertia(lab)
    wr = lab.weight_on_bit_n * lab.bit_radius_m
    g = lab.stribeck_decay / lab.stribeck_velocity_rad_s

    def rates(_t, y):
        theta, z = y
        friction = lab.bit_viscous_damping_n_m_s * z + wr * (
            lab.mu_coulomb + (lab.mu_static - lab.mu_coulomb) * math.exp(-g * abs(z))
        )
        return [omega0 - k * theta / ca - z, (k * theta - friction) / ieq]

    run = run_well(lab, 2.0, omega0)
    exact = solve_ivp(
        rates,
        (0.0, 2.0),
        [0.0, omega0],
        t_eval=run["time"][run["time"] <= 2.0],
        rtol=1e-10,
        atol=1e-12,
    )
    assert run["bit_speed"].min() > 1.0  # it never stuck
    np.testing.assert_allclose(run["bit_speed"][: exact.t.size], exact.y[1], atol=1e-6)
    np.testing.assert_allclose(run["surface_torque"][: exact.t.size], k * exact.y[0], atol=1e-9)
    speed = omega0 - k * exact.y[0] / ca
    np.testing.assert_allclose(run["surface_speed"][: exact.t.size], speed, atol=1e-9)


def test_a_top_too_slow_to_beat_static_friction_leaves_the_bit_stuck(lab):
    """Stuck, the twist settles at c_a Omega / k: the bit holds while c_a Omega is below
    static friction, and breaks away above it."""
    soft = lab.with_changes(top_damping_n_m_s=0.1)  # the twist settles in c_a / k = 0.8 s
    static = soft.weight_on_bit_n * soft.bit_radius_m * soft.mu_static
    held = run_well(soft, 12.0, 0.9 * static / soft.top_damping_n_m_s)
    late = held["time"] > 6.0
    assert np.all(held["bit_speed"][late] == 0.0)
    assert held["torque_on_bit"][-1] == pytest.approx(0.9 * static, rel=1e-3)
    moving = run_well(soft, 12.0, 1.5 * static / soft.top_damping_n_m_s)
    assert moving["bit_speed"][moving["time"] > 6.0].max() > 0.1


def test_the_lab_rig_stick_slips_with_a_period_of_its_mode(lab):
    run = run_well(lab, 10.0, 6.0)
    z = run["bit_speed"][run["time"] > 2.0]
    assert 0.1 < np.mean(z < 0.05) < 0.6
    mode_period = 2 * math.pi / first_torsional_mode(lab)
    assert first_torsional_mode(lab) == pytest.approx(
        math.sqrt(_stiffness(lab) / lumped_inertia(lab))
    )
    onsets = np.flatnonzero((z[1:] < 0.05) & (z[:-1] >= 0.05))
    period = np.mean(np.diff(run["time"][run["time"] > 2.0][onsets]))
    assert mode_period < period < 2.0 * mode_period


def test_the_model_is_optional_in_a_well_file_and_written_back(tmp_path, lab, well):
    assert well.string_model == "wave"
    path = tmp_path / "lab.toml"
    path.write_text(well_toml(lab))
    assert load_well(path) == lab
    assert 'model = "lumped"' in path.read_text()


def test_only_a_lumped_string_may_be_shorter_than_a_millisecond(lab):
    assert lab.constants().tau < 1e-3
    with pytest.raises(WellError, match="takes shorter strings"):
        lab.with_changes(string_model="wave")
    with pytest.raises(WellError, match=r"string\.model: expected one of wave, lumped"):
        lab.with_changes(string_model="spring")


def test_a_wave_history_is_refused_on_a_lumped_string(lab):
    from plant_emulator.stepper import DrillstringStepper

    stepper = DrillstringStepper(lab, 6.0)
    with pytest.raises(ValueError, match="the string is lumped"):
        stepper.set_history(np.ones(3), np.zeros(3), np.ones(3))


def _lumped_run(well, controller, setpoint, top_drive=None, duration=30.0):
    import dataclasses

    from hil.engines.simulate import EngineOptions, simulate
    from hil.scenarios.scenario import engagement

    tables = {} if top_drive is None else {"top_drive": dataclasses.asdict(top_drive)}
    case = engagement(setpoint, controller, duration_s=duration, well=well, tables=tables)
    return simulate(case, EngineOptions(every_step=True))


def test_a_drive_with_inertia_turns_a_lumped_string_at_its_reference(well):
    """The paper's well as one lumped mode behind the NORCE drive: at steady state the
    motor gives what the bit takes, c_a (Omega - v) = k theta = T(z) with z = v."""
    from plant_emulator.friction import sliding_bit_torque
    from plant_emulator.top_drive import TopDriveSettings

    lumped = well.with_changes(string_model="lumped")
    run = _lumped_run(lumped, "stiff", 30.0, TopDriveSettings(inertia_kg_m2=2900.0), 40.0)
    tail = run.t > 30.0
    assert np.mean(run.top_drive_speed[tail]) == pytest.approx(30.0, abs=1e-3)
    z = np.mean(run.bit_speed[tail])
    assert np.mean(run.surface_torque[tail]) == pytest.approx(
        float(sliding_bit_torque(lumped, z)), rel=1e-3
    )


def test_a_motor_on_its_torque_speed_line_gives_its_slope_times_the_speed_it_loses(well):
    """T_m = s (Omega_ref - Omega): at steady state the bit's torque, so the motor turns
    T / s below its no-load speed."""
    from plant_emulator.top_drive import TopDriveSettings

    lumped = well.with_changes(string_model="lumped")
    line = TopDriveSettings(inertia_kg_m2=2900.0, torque_line_n_m_s=20_000.0)
    run = _lumped_run(lumped, "stiff", 30.0, line, 40.0)
    tail = run.t > 30.0
    torque = np.mean(run.surface_torque[tail])
    assert np.mean(run.top_drive_speed[tail]) == pytest.approx(30.0 - torque / 20_000.0, abs=2e-3)


def test_the_product_holds_its_request_on_a_lumped_string(well):
    lumped = well.with_changes(string_model="lumped")
    run = _lumped_run(lumped, "product", 8.0, duration=40.0)
    tail = run.t > 20.0
    assert np.mean(run.bit_speed[tail] < 0.1) == 0.0
    assert np.mean(run.bit_speed[tail]) == pytest.approx(8.0, rel=0.01)


def test_the_compiled_engine_runs_a_law_on_a_lumped_string(well):
    """The studies' engine (the law compiled in the plant's loop) dispatches to the lumped
    mode too: the product holds 8 rad/s there as on the runtime."""
    from hil.engines.simulate import EngineOptions, simulate
    from hil.scenarios.scenario import engagement

    lumped = well.with_changes(string_model="lumped")
    case = engagement(10.0, "product", setpoint=8.0, duration_s=40.0, well=lumped)
    run = simulate(case, EngineOptions(engine="compiled", every_step=True))
    tail = run.t > 20.0
    assert np.mean(run.bit_speed[tail] < 0.1) == 0.0
    assert np.mean(run.bit_speed[tail]) == pytest.approx(8.0, rel=0.01)
