"""In-process simulation in virtual time: the drillstring with no controller or the law (26).

No transports and no wall clock: a 60 s scenario takes a few milliseconds, so the same
function serves the CLI, the figures and batch sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.law import DelayedFeedbackGains
from controller.well import Well
from hil.studies.fast_loop import DERIVATIVE_MODES, run_delayed_feedback
from plant_emulator import kernel
from plant_emulator.disturbance import bounded_disturbance
from plant_emulator.stepper import DEFAULT_MAX_STEP_S, TRACE_COLUMNS, DrillstringStepper

CONTROLLERS = ("none", "paper")


@dataclass(frozen=True)
class Scenario:
    """One in-process run.  ``controller`` is ``none`` (Omega = Omega0) or ``paper`` (26)."""

    omega0: float
    duration: float = 30.0
    controller: str = "none"
    gains: DelayedFeedbackGains = field(default_factory=DelayedFeedbackGains)
    derivative: str = "centered"
    disturbance: float = 0.0
    seed: int = 0
    max_step: float = DEFAULT_MAX_STEP_S
    controller_tau: float | None = None

    def __post_init__(self) -> None:
        for name in ("omega0", "duration", "disturbance", "max_step"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.duration <= 0.0:
            raise ValueError(f"duration must be > 0, got {self.duration}")
        if self.disturbance < 0.0:
            raise ValueError(f"disturbance bound must be >= 0, got {self.disturbance}")
        if self.max_step <= 0.0:
            raise ValueError(f"max_step must be > 0, got {self.max_step}")
        if self.controller_tau is not None and not (
            math.isfinite(self.controller_tau) and self.controller_tau > 0.0
        ):
            raise ValueError(f"controller_tau must be > 0, got {self.controller_tau!r}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.derivative not in DERIVATIVE_MODES:
            raise ValueError(
                f"derivative must be one of {tuple(DERIVATIVE_MODES)}, got {self.derivative!r}"
            )


@dataclass(frozen=True)
class Trace:
    """Sampled signals of a run, one entry per plant step (t = 0 included)."""

    t: np.ndarray
    bit_speed: np.ndarray
    top_drive_speed: np.ndarray
    torque_on_bit: np.ndarray
    axial_y: np.ndarray
    surface_speed: np.ndarray
    surface_torque: np.ndarray
    stuck: np.ndarray

    def columns(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in TRACE_COLUMNS}


def simulate(well: Well, scenario: Scenario, stepper: DrillstringStepper | None = None) -> Trace:
    """Run ``scenario`` on ``well`` from the engagement of the bit at t = 0.

    A prepared ``stepper`` (for instance one given an initial history) replaces the
    default start.  ``controller_tau`` makes the law's delay differ from the string's.
    """
    if stepper is None:
        stepper = DrillstringStepper(well, scenario.omega0, scenario.max_step)
    step = stepper.grid.step
    lag = stepper.grid.steps_per_delay
    if scenario.controller_tau is not None:
        lag = max(2, round(scenario.controller_tau / step))
        if lag + 2 > stepper.grid.steps_per_round_trip:
            raise ValueError("controller_tau must stay below twice the string's delay")
    n_steps = math.ceil(scenario.duration / step)
    disturbance = bounded_disturbance(n_steps, step, scenario.disturbance, scenario.seed)
    initial = stepper.current_row()
    if scenario.controller == "none":
        rows = stepper.run(np.full(n_steps, scenario.omega0), disturbance)
    else:
        rows = np.empty((n_steps, kernel.N_OUT))
        run_delayed_feedback(
            stepper.params,
            stepper.history,
            stepper.scalars,
            scenario.omega0,
            scenario.gains.k0,
            scenario.gains.k1,
            DERIVATIVE_MODES[scenario.derivative],
            lag,
            disturbance,
            rows,
        )
    rows = np.vstack([initial[None, :], rows])
    return trace_from_rows(step, rows)


def trace_from_rows(step: float, rows: np.ndarray) -> Trace:
    return Trace(
        t=np.arange(rows.shape[0]) * step,
        bit_speed=rows[:, kernel.O_Z],
        top_drive_speed=rows[:, kernel.O_OMEGA],
        torque_on_bit=rows[:, kernel.O_TOB],
        axial_y=rows[:, kernel.O_Y],
        surface_speed=rows[:, kernel.O_SURF_SPEED],
        surface_torque=rows[:, kernel.O_SURF_TORQUE],
        stuck=rows[:, kernel.O_STUCK] > 0.5,
    )
