"""The neutral-form stepper against the distributed model (1)-(2) solved directly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_emulator.reference import simulate_distributed
from plant_emulator.stepper import DrillstringStepper


@pytest.mark.slow
# measured: 0.27 % of the swing at 10 rad/s (stick-slip: break-away instants on two grids),
# 0.008 % at 40 rad/s; the limits sit about twice above
@pytest.mark.parametrize(("omega0", "limit"), [(10.0, 0.005), (40.0, 2e-4)])
def test_bit_speed_agrees_with_the_wave_equation(well, omega0, limit):
    duration = 10.0
    stepper = DrillstringStepper(well, omega0)
    n = math.ceil(duration / stepper.grid.step)
    z = stepper.run(np.full(n, omega0))[:, 0]
    t = np.arange(1, n + 1) * stepper.grid.step
    ref = simulate_distributed(well, omega0, duration, segments=1000, courant=0.5)
    z_ref = np.interp(t, ref.t, ref.bit_speed)
    span = np.ptp(z_ref)
    assert span > 5.0
    assert np.max(np.abs(z - z_ref)) <= limit * span
    if omega0 == 10.0:
        assert np.mean(ref.bit_speed == 0.0) > 0.3, "the reference must stick-slip too"


def test_reference_solver_rests_on_the_same_steady_state(well):
    from plant_emulator.friction import steady_bit_speed

    ref = simulate_distributed(well, 60.0, 40.0, segments=200, courant=0.9)
    assert abs(ref.bit_speed[-1] - steady_bit_speed(well, 60.0)) < 1e-3
    with pytest.raises(ValueError):
        simulate_distributed(well, 60.0, 1.0, courant=1.5)
