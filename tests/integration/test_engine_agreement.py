"""The compiled engine models the sensing path it claims: it agrees with the controller's
runtime in lockstep (the offline twin of a lockstep ``hil run``) on the same scenario,
within 1 % RMS of the bit speed over the last half of the run and 5 % over the whole,
for every law and sensing mode."""

from __future__ import annotations

import numpy as np
import pytest

from controller.laws import LAWS
from hil.engines.simulate import EngineOptions, simulate
from hil.scenarios.scenario import Scenario, engagement

SCALE_FLOOR = 1.0  # rad/s: a stuck bit's RMS is no scale
# (26) alone leaves the bit K1-proportionally below Omega0 and stuck below about 12 rad/s,
# on the edge of break-away, where any two runs part: its case is one where the bit turns
SETPOINTS = {"paper": 20.0}


FAST = {"product", "softspeed"}  # in the fast tier; every other law in the full one


def _cases() -> list:
    cases = []
    for name, law in sorted(LAWS.items()):
        modes = ("mwd", "surface", "fused") if law.reads_bit_speed else ("mwd",)
        marks = () if name in FAST else (pytest.mark.slow,)
        cases += [
            pytest.param(name, mode, SETPOINTS.get(name, 10.0), marks=marks) for mode in modes
        ]
    cases += [("product", mode, 5.0) for mode in ("mwd", "surface", "fused")]
    return cases


def relative_rms(scenario: Scenario) -> tuple[float, float]:
    """RMS of compiled - runtime bit speed over the last half and the whole run, relative
    to the runtime's RMS bit speed there."""
    compiled = simulate(scenario, EngineOptions())
    runtime = simulate(scenario, EngineOptions(engine="runtime"))
    z_compiled = np.interp(runtime.t, compiled.t, compiled.bit_speed)
    z_runtime = runtime.bit_speed

    def rms(where: np.ndarray) -> float:
        gap = np.sqrt(np.mean((z_compiled[where] - z_runtime[where]) ** 2))
        return float(gap / max(np.sqrt(np.mean(z_runtime[where] ** 2)), SCALE_FLOOR))

    return rms(runtime.t > runtime.t[-1] / 2), rms(np.ones_like(runtime.t, dtype=bool))


@pytest.mark.parametrize(("law", "sensing", "setpoint"), _cases())
def test_the_compiled_engine_agrees_with_the_runtime(law, sensing, setpoint):
    scenario = engagement(
        setpoint, law, setpoint=setpoint, duration_s=20.0, tables={"law": {"sensing": sensing}}
    )
    last_half, whole = relative_rms(scenario)
    assert last_half <= 0.01, (law, sensing, last_half)
    assert whole <= 0.05, (law, sensing, whole)


def test_the_mud_pulse_link_is_modelled():
    scenario = engagement(
        10.0,
        "product",
        setpoint=8.0,
        duration_s=60.0,
        tables={"law": {"sensing": "fused"}, "mwd": {"profile": "mud_pulse"}},
    )
    last_half, whole = relative_rms(scenario)
    assert last_half <= 0.01 and whole <= 0.05


def test_exact_sensing_differs_from_the_modelled_path():
    """Without the model the engine reads the plant's own history: a run that differs."""
    scenario = engagement(
        10.0, "product", setpoint=5.0, duration_s=10.0, tables={"law": {"sensing": "surface"}}
    )
    modelled = simulate(scenario, EngineOptions())
    exact = simulate(scenario, EngineOptions(exact_sensing=True))
    assert np.max(np.abs(modelled.bit_speed - exact.bit_speed)) > 1e-3
