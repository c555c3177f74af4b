"""The law (26) and its derivative channel."""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np
import pytest

from controller.laws import LawContext, LawInputs
from controller.laws.paper import PAPER_K0, PAPER_K1, PaperLaw, PaperTuning
from controller.laws.settings import LawSettings
from controller.safety import CommandLimiter, SafetySettings
from hil.engines.fast_loop import backward_difference, centered_difference
from hil.engines.simulate import EngineOptions, simulate
from hil.scenarios.scenario import engagement, with_safety
from plant_emulator.actuator import ActuatorSettings, TopDrive
from plant_emulator.stepper import DrillstringStepper
from rigkit.settings import MAX_ACCELERATION, MAX_SPEED_RAD_S, SettingsError


def _paper(setpoint=10.0, **tuning):
    return PaperLaw(PaperTuning(**tuning), LawContext(setpoint, 0.1, 0.0, 120.0))


def test_paper_gains_and_formula():
    g = PaperTuning()
    assert (g.k0, g.k1) == (PAPER_K0, PAPER_K1) == (-0.1264, 0.3984)
    step = _paper().step(LawInputs(12.0, 3.0, 0.0, 0.0, 0.005))
    assert step.u == pytest.approx(-0.1264 * 3.0 + 0.3984 * 2.0)
    assert step.target == pytest.approx(10.0 + step.u)
    assert _paper().step(LawInputs(10.0, 0.0, 0.0, 0.0, 0.005)).target == 10.0
    with pytest.raises(SettingsError, match="k1"):
        PaperTuning(0.0, float("nan"))
    with pytest.raises(SettingsError, match="k1"):
        LawSettings(mode="paper", tunings={"paper": {"k1": float("inf")}})


def test_centered_derivative_is_time_aligned_and_backward_is_not():
    w, h, t0 = 7.0, 1e-3, 0.3
    exact = w * math.cos(w * t0)
    c = centered_difference(math.sin(w * (t0 - h)), math.sin(w * (t0 + h)), h)
    b = backward_difference(math.sin(w * (t0 - h)), math.sin(w * t0), h)
    assert abs(c - exact) < 1e-4
    assert abs(b - exact) > 10 * abs(c - exact)
    # the backward difference is the derivative half a sample earlier
    assert b == pytest.approx(w * math.cos(w * (t0 - h / 2)), abs=1e-4)


def _stepwise_closed_loop(well, law_name, omega0, setpoint, duration, safety, actuator):
    """The plant stepped in Python; the interpreted law and the limiter command each step,
    the plant's velocity source following at its acceleration."""
    law = LawSettings(mode=law_name, setpoint=setpoint).build(safety)
    limiter = CommandLimiter(safety, omega0)
    drive = TopDrive(actuator, omega0)
    stepper = DrillstringStepper(well, omega0)
    h, m = stepper.grid.step, stepper.grid.steps_per_delay
    z_hist = deque([omega0] * (m + 2), maxlen=m + 2)  # z(t_k - (m+1) h) ... z(t_k)
    sample = stepper.sample()
    out = []
    for k in range(math.ceil(duration / h)):
        # at t_{k+1}: z(t_{k+1} - tau) = z_hist[-m], its neighbours one sample either side
        z_lag = z_hist[-m]
        zdot = (z_hist[-m + 1] - z_hist[-m - 1]) / (2.0 * h)
        x = LawInputs(z_lag, zdot, sample.surface_speed, sample.surface_torque, h)
        if k == 0:
            law.start(limiter.command, x)
        command = limiter.limit(law.step(x).target, h)
        limiter.commit(command, True)
        drive.command(command)
        sample = stepper.step(drive.advance(h))
        z_hist.append(sample.bit_speed)
        out.append(sample.bit_speed)
    return np.array(out)


@pytest.mark.parametrize(
    ("law", "omega0", "setpoint"),
    [
        ("paper", 10.0, 10.0),
        ("paper", 40.0, 40.0),
        ("product", 10.0, 5.0),
        ("product", 10.0, 20.0),
        ("paper_pi", 10.0, 5.0),
        ("stiff", 10.0, 5.0),
        ("stiff_trim", 10.0, 5.0),
        ("softtorque", 10.0, 5.0),
        ("softspeed", 10.0, 5.0),
        ("ztorque", 10.0, 5.0),
    ],
)
def test_compiled_loop_is_the_controller_law_sample_for_sample(well, law, omega0, setpoint):
    duration = 5.0
    safety = (
        SafetySettings.unchecked(max_speed=1e6, max_acceleration=1e9)
        if law == "paper"
        else SafetySettings()
    )
    actuator = (
        ActuatorSettings(max_speed=MAX_SPEED_RAD_S, max_acceleration=MAX_ACCELERATION)
        if law == "paper"
        else ActuatorSettings()
    )
    scenario = engagement(
        omega0,
        law,
        setpoint=setpoint,
        duration_s=duration,
        well=well,
        tables={"actuator": dataclasses.asdict(actuator)},
    )
    fast = simulate(
        with_safety(scenario, safety), EngineOptions(every_step=True, exact_sensing=True)
    )
    slow = _stepwise_closed_loop(well, law, omega0, setpoint, duration, safety, actuator)
    assert np.max(np.abs(fast.bit_speed[1:] - slow)) < 1e-9
    if law == "paper":  # the limiter set wide: (26) as printed, as with no limiter at all
        ideal = simulate(
            engagement(omega0, law, duration_s=duration, well=well),
            EngineOptions(every_step=True, ideal_actuator=True, exact_sensing=True),
        )
        assert np.max(np.abs(ideal.bit_speed - fast.bit_speed)) < 1e-9


def test_centered_derivative_closed_loop_matches_the_exact_derivative(well):
    run = engagement(
        40.0,
        "paper",
        duration_s=30.0,
        well=well,
        tables={"scenario": {"disturbance": 0.5, "seed": 2}},
    )
    exact = simulate(run, EngineOptions(derivative="exact", every_step=True, ideal_actuator=True))
    centered = simulate(
        run, EngineOptions(every_step=True, ideal_actuator=True, exact_sensing=True)
    )
    gap = np.abs(exact.bit_speed - centered.bit_speed)
    assert np.max(gap) < 2e-3 * np.ptp(exact.bit_speed)  # the engagement kink
    assert np.max(gap[exact.t > 5.0]) < 1e-3


def test_a_derivative_one_sample_late_breaks_the_neutral_cancellation(well):
    """d - b K0 ~ 0 only if z' is taken at t - tau; one sample late the loop diverges."""
    run = engagement(
        40.0, "paper", duration_s=20.0, well=well, tables={"scenario": {"disturbance": 0.1}}
    )
    late = simulate(
        run, EngineOptions(derivative="exact_late", every_step=True, ideal_actuator=True)
    )
    aligned = simulate(run, EngineOptions(every_step=True, ideal_actuator=True, exact_sensing=True))
    tail = late.t > 15.0
    assert np.ptp(late.top_drive_speed[tail]) > 100.0
    assert np.ptp(aligned.top_drive_speed[tail]) < 1.0
