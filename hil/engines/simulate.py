"""In-process simulation in virtual time: the drillstring open loop or under any registered law.

No transports and no wall clock.  Two engines run a law:

* ``runtime`` (the CLI's default): the controller's own runtime (delay line, safety,
  command limiter, the MWD link's codec) at ``rate_hz``, fed by the emulated MWD tool at
  its defaults (200 Hz, 20 ms latency), in lockstep with the plant: the offline twin of a
  lockstep HIL run; a 60 s case takes about a second;
* ``compiled`` (the Python default, for figures and sweeps): the law's own kernels compiled
  inside the plant's loop (:mod:`hil.engines.fast_loop`), sampling the bit speed on the
  plant's grid with no link at all; a 60 s case takes milliseconds.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hil.engines.fast_loop import DERIVATIVE_MODES, compiled_loop
from hil.engines.names import ENGINES, OPEN_LOOP, controller_names
from hil.evaluation.signals import Signals, signals_from_records, signals_from_rows
from plant_emulator import kernel
from plant_emulator.disturbance import bounded_disturbance
from plant_emulator.stepper import DEFAULT_MAX_STEP_S, DrillstringStepper
from plant_emulator.top_drive import TopDriveSettings, initial_state
from rigkit.well import Well

if TYPE_CHECKING:  # the controller's configs load its whole runtime: imported when used
    from controller.laws.settings import LawSettings
    from controller.safety import SafetySettings

RUNTIME_RATE_HZ = 200.0


def ideal_actuator() -> SafetySettings:
    """No command limiter: limits no command reaches (the paper's ideal velocity source)."""
    from controller.safety import SafetySettings

    return SafetySettings.unchecked(
        min_speed=-1e300, max_speed=1e300, max_acceleration=1e300, drive_rating_rad_s=1e300
    )


def product_safety() -> SafetySettings:
    """The controller's ``[safety]`` defaults: the product's command limits."""
    from controller.safety import SafetySettings

    return SafetySettings()


@dataclass(frozen=True)
class Case:
    """One offline run: the bit engages at t = 0 with the top drive at ``omega0``.

    ``controller`` is ``none`` or a law name; ``setpoint`` is the requested bit speed (the
    law's ``setpoint``; default ``omega0``, which is (26)'s Omega0); ``tuning`` the law's
    own keys (e.g. ``{"k0": ..., "k1": ...}``); ``safety`` the command limiter (default: the
    controller's ``[safety]`` defaults; None: the paper's ideal velocity source, no limits).
    ``controller_tau`` makes the law's delay differ from the string's, ``law_well`` the well
    the law is tuned on (None: the plant's own; a robustness case runs a perturbed plant
    under a law tuned on the nominal well).  ``engine`` is described in the module
    docstring; ``rate_hz`` is the control rate (None: 200 Hz for the runtime engine, every
    plant step for the compiled one).  ``top_drive`` is the plant's top drive (None: the
    paper's velocity source).
    """

    omega0: float
    duration: float = 30.0
    controller: str = OPEN_LOOP
    setpoint: float | None = None
    tuning: dict[str, Any] = field(default_factory=dict)
    derivative: str = "centered"
    disturbance: float = 0.0
    seed: int = 0
    max_step: float = DEFAULT_MAX_STEP_S
    controller_tau: float | None = None
    safety: SafetySettings | None = field(default_factory=product_safety)
    engine: str = "compiled"
    rate_hz: float | None = None
    law_well: Well | None = None
    top_drive: TopDriveSettings | None = None

    def __post_init__(self) -> None:
        for name in ("omega0", "duration", "disturbance", "max_step"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.setpoint is not None and not math.isfinite(self.setpoint):
            raise ValueError(f"setpoint must be finite, got {self.setpoint!r}")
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
        if self.controller not in controller_names():
            raise ValueError(
                f"controller must be one of {controller_names()}, got {self.controller!r}"
            )
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if self.rate_hz is not None and not (
            math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 5000.0
        ):
            raise ValueError(f"rate_hz must lie in [1, 5000], got {self.rate_hz!r}")
        if self.derivative not in DERIVATIVE_MODES:
            raise ValueError(
                f"derivative must be one of {tuple(DERIVATIVE_MODES)}, got {self.derivative!r}"
            )

    @property
    def requested(self) -> float:
        return self.omega0 if self.setpoint is None else self.setpoint

    def law_settings(self, tau: float) -> LawSettings:
        """The ``[law]`` table this case runs, as the controller service would read it."""
        from controller.laws.settings import LawSettings

        return LawSettings(
            mode=self.controller,
            setpoint=self.requested,
            tau=self.controller_tau or tau,
            tunings={self.controller: dict(self.tuning)} if self.tuning else {},
        )


CHUNK_STEPS = 1 << 15  # plant steps a compiled call advances (about a minute)


def simulate(well: Well, case: Case, stepper: DrillstringStepper | None = None) -> Signals:
    """Run ``case`` on ``well`` from the engagement of the bit at t = 0, every plant step
    kept (for a run of hours, :func:`simulate_blocks` streams instead).

    A prepared ``stepper`` (for instance one given an initial history) replaces the
    default start.
    """
    if case.engine == "runtime" and case.controller != OPEN_LOOP:
        if stepper is not None:
            raise ValueError("a prepared stepper needs the compiled engine")
        return _simulate_runtime(well, case)
    step, blocks = simulate_blocks(well, case, stepper)
    return signals_from_rows(step, np.vstack([b.copy() for b in blocks]))


def simulate_blocks(
    well: Well, case: Case, stepper: DrillstringStepper | None = None
) -> tuple[float, Iterator[np.ndarray]]:
    """The plant step and the run's output rows block by block (compiled engine): the
    first block starts with the row at t = 0; a block is only valid until the next one
    is asked for (one buffer serves them all), so memory does not grow with the run."""
    if stepper is None:
        stepper = DrillstringStepper(well, case.omega0, case.max_step)
    step = stepper.grid.step
    lag = stepper.grid.steps_per_delay
    if case.controller_tau is not None:
        lag = max(2, round(case.controller_tau / step))
        if lag + 2 > stepper.grid.steps_per_round_trip:
            raise ValueError("controller_tau must stay below twice the string's delay")
    n_steps = math.ceil(case.duration / step)
    drive = case.top_drive or TopDriveSettings()
    law = None
    if case.controller != OPEN_LOOP or drive.inertial:
        every = 1 if case.rate_hz is None else max(1, round(1.0 / (case.rate_hz * step)))
        law = LawRun(stepper, case, lag, every)
    return step, _blocks(stepper, case, n_steps, law)


def _blocks(
    stepper: DrillstringStepper, case: Case, n_steps: int, law: LawRun | None
) -> Iterator[np.ndarray]:
    """Blocks computed one ahead on a worker thread (the compiled loops release the GIL),
    so the caller's work on a block overlaps the next block's steps; two buffers take
    turns."""
    step = stepper.grid.step
    chunk = CHUNK_STEPS if law is None else law.every * math.ceil(CHUNK_STEPS / law.every)
    disturbance = (
        bounded_disturbance(n_steps, step, case.disturbance, case.seed)
        if case.disturbance > 0.0
        else None
    )
    quiet = np.zeros(chunk)
    omega = np.full(chunk, case.omega0)
    buffers = [np.empty((chunk + 1, kernel.N_OUT)) for _ in range(2)]
    buffers[0][0] = stepper.current_row()
    starts = list(range(0, n_steps, chunk))

    def compute(i: int) -> np.ndarray:
        start = starts[i]
        count = min(chunk, n_steps - start)
        rows = buffers[i % 2][1 : 1 + count]
        dist = quiet[:count] if disturbance is None else disturbance[start : start + count]
        if law is None:
            stepper.run_into(omega[:count], dist, rows)
        else:
            law.advance(dist, rows)
        return buffers[0][: 1 + count] if i == 0 else rows

    if not starts:
        return
    with ThreadPoolExecutor(max_workers=1) as worker:
        ahead = worker.submit(compute, 0)
        for i in range(len(starts)):
            block = ahead.result()
            if i + 1 < len(starts):
                ahead = worker.submit(compute, i + 1)
            yield block


class LawRun:
    """A case's law, compiled into the plant's loop, advanced block by block; the open
    loop on a top drive with inertia is the stiff law holding Omega0."""

    def __init__(self, stepper: DrillstringStepper, case: Case, lag_steps: int, every: int):
        from controller.laws.stiff import StiffLaw

        safety = case.safety or ideal_actuator()
        self.limits = np.array([safety.min_speed, safety.max_speed, safety.max_acceleration])
        if case.controller == OPEN_LOOP:  # the drive's own speed loop holds Omega0
            case = replace(case, controller=StiffLaw.name, setpoint=case.omega0)
        self.law = case.law_settings(stepper.constants.tau).build(
            safety, case.law_well or stepper.well
        )
        self.loop, self.update, self.engage = compiled_loop(type(self.law))
        self.stepper = stepper
        self.derivative = DERIVATIVE_MODES[case.derivative]
        self.lag_steps = lag_steps
        self.every = every
        self.drive = (case.top_drive or TopDriveSettings()).params()
        self.drive_state = initial_state(stepper.current_row()[kernel.O_OMEGA])
        self.carry = np.zeros(2)  # last command, engaged

    def advance(self, disturbance: np.ndarray, out: np.ndarray) -> None:
        s = self.stepper
        self.loop(
            self.update,
            self.engage,
            s.params,
            s.history,
            s.scalars,
            self.law.params,
            self.law.state,
            self.limits,
            self.derivative,
            self.lag_steps,
            self.every,
            s.current_row(),
            disturbance,
            out,
            self.drive,
            self.drive_state,
            self.carry,
        )
        if out.shape[0]:
            s.note_row(out[-1])


def _simulate_runtime(well: Well, case: Case) -> Signals:
    from controller.config import ControllerConfig
    from controller.service_settings import LoopSettings
    from hil.engines.virtual_loop import run_in_process
    from plant_emulator.config import PlantConfig, PlantLoopSettings, RunSettings

    tau = (case.law_well or well).constants().tau
    rate_hz = case.rate_hz or RUNTIME_RATE_HZ
    if case.derivative != "centered":
        raise ValueError("the runtime engine takes z'(t - tau) from its delay line's centred fit")
    plant = PlantConfig(
        scenario=RunSettings(
            omega0=case.omega0,
            duration_s=case.duration,
            disturbance=case.disturbance,
            seed=case.seed,
        ),
        loop=PlantLoopSettings(mode="lockstep", control_rate_hz=rate_hz, max_step_s=case.max_step),
        top_drive=case.top_drive or TopDriveSettings(),
    )
    controller = ControllerConfig(
        law=case.law_settings(tau),
        safety=case.safety or ideal_actuator(),
        loop=LoopSettings(mode="lockstep", rate_hz=rate_hz),
    )
    records = run_in_process(plant, controller, well, law_well=case.law_well).records
    return signals_from_records(records)
