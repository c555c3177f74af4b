"""The top drive with inertia and its own speed loop, against physics known independently."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.engines.simulate import EngineOptions, simulate
from hil.scenarios.scenario import engagement
from plant_emulator.friction import steady_bit_speed
from plant_emulator.top_drive import TopDriveSettings
from rigkit.settings import SettingsError
from rigkit.well import default_well

WELL = default_well()
NORCE_DRIVE = TopDriveSettings(inertia_kg_m2=2900.0)


def _drive(top_drive):
    return {} if top_drive is None else {"top_drive": dataclasses.asdict(top_drive)}


def _run(top_drive, controller="stiff", setpoint=30.0, duration=40.0):
    case = engagement(
        setpoint, controller, duration_s=duration, well=WELL, tables=_drive(top_drive)
    )
    return simulate(case, EngineOptions(every_step=True))


def test_a_speed_loop_far_stiffer_than_the_coupling_is_the_velocity_source():
    """K_p = J 200 rad/s = 580 kN m s, 290 times c_a: the drive is the source (6)."""
    stiff = TopDriveSettings(inertia_kg_m2=2900.0, bandwidth_rad_s=200.0)
    source = _run(None, duration=10.0)
    drive = _run(stiff, duration=10.0)
    assert np.max(np.abs(drive.bit_speed - source.bit_speed)) < 0.05  # 0.2 % of 30 rad/s
    softer = _run(TopDriveSettings(inertia_kg_m2=2900.0, bandwidth_rad_s=10.0), duration=10.0)
    assert np.max(np.abs(softer.bit_speed - source.bit_speed)) > 0.2  # and the model shows it


def test_the_drive_holds_its_reference_and_the_string_its_steady_state():
    """The PI removes the speed error; at steady state the coupling carries the bit's
    torque, c_a (Omega - z) = T(z) (the open-loop equilibrium, solved by bracketing)."""
    run = _run(NORCE_DRIVE)
    tail = run.t > 30.0
    assert np.mean(run.top_drive_speed[tail]) == pytest.approx(30.0, abs=1e-3)
    assert np.mean(run.bit_speed[tail]) == pytest.approx(steady_bit_speed(WELL, 30.0), abs=1e-3)


def test_a_drive_at_its_torque_limit_cannot_keep_the_bit_turning():
    weak = TopDriveSettings(inertia_kg_m2=2900.0, torque_limit_n_m=5_000.0)
    run = _run(weak, duration=60.0)
    tail = run.t > 40.0
    coulomb = WELL.weight_on_bit_n * WELL.bit_radius_m * WELL.mu_coulomb
    assert coulomb > 5_000.0
    # what the motor cannot give, the string cannot pass on (on average, J Omega' -> 0)
    assert np.mean(np.abs(run.surface_torque[tail])) <= 5_000.0 * 1.01
    assert np.mean(run.stuck[tail]) > 0.5


def test_every_law_that_holds_10_rad_s_holds_it_on_the_drive_with_inertia():
    for law in ("softtorque", "softspeed", "ztorque", "product"):
        run = _run(NORCE_DRIVE, controller=law, setpoint=10.0, duration=60.0)
        tail = run.t > 30.0
        assert not np.any(run.stuck[tail]), law
        assert np.mean(run.bit_speed[tail]) == pytest.approx(10.0, rel=0.02), law


@pytest.mark.parametrize(
    ("key", "value"),
    [("inertia_kg_m2", -1.0), ("torque_limit_n_m", 0.0), ("bandwidth_rad_s", float("nan"))],
)
def test_bad_drive_settings_name_the_key(key, value):
    with pytest.raises(SettingsError, match=rf"top_drive\.{key}: must (lie in|be finite)"):
        TopDriveSettings(**{key: value})


def test_the_emulator_runs_the_same_drive_as_the_study_loop():
    """The plant service's top drive (``[top_drive]``, behind the controller's runtime and
    the MWD link) and the compiled study loop's give the same run."""
    case = engagement(
        10.0, "product", setpoint=8.0, duration_s=40.0, well=WELL, tables=_drive(NORCE_DRIVE)
    )
    emulated = simulate(case, EngineOptions(engine="runtime"))
    compiled = simulate(case, EngineOptions(every_step=True))
    for a in range(10, 40, 5):  # 5 s means, past the break-away
        window = (emulated.t > a) & (emulated.t < a + 5)
        window_c = (compiled.t > a) & (compiled.t < a + 5)
        assert np.mean(emulated.bit_speed[window]) == pytest.approx(
            np.mean(compiled.bit_speed[window_c]), rel=0.005
        )
    tail = emulated.t > 30.0
    assert not np.any(emulated.stuck[tail])
    # steady state: the coupling carries the surface torque, c_a (Omega - v) = S
    slip = np.mean(emulated.top_drive_speed[tail] - emulated.surface_speed[tail])
    torque = np.mean(emulated.surface_torque[tail])
    assert slip * WELL.top_damping_n_m_s == pytest.approx(torque, rel=1e-3)
