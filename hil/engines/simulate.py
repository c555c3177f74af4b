"""In-process simulation of a scenario in virtual time: no transports, no wall clock.

Two engines run a scenario (:class:`~hil.scenarios.scenario.Scenario`):

* ``runtime`` (the CLI's default): the controller's own runtime (delay line, safety,
  command limiter, the MWD link's codec) at the scenario's control rate, fed by the
  emulated MWD tool of its ``[mwd]`` table, in lockstep with the plant: the offline twin of
  a lockstep HIL run (:mod:`hil.engines.virtual_loop`); a 60 s run takes about a second;
* ``compiled`` (the studies' default): the law's own kernels compiled inside the plant's
  loop (:mod:`hil.engines.fast_loop`), sampling the bit speed on the plant's grid with no
  link at all; a 60 s run takes milliseconds.

Both build the law as the controller does, on the well the scenario tells it
(``Scenario.law_well``), never on the plant's own unless the scenario says so.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from controller.safety import SafetySettings
from hil.engines import sensing
from hil.engines.fast_loop import DERIVATIVE_MODES, compiled_loop
from hil.engines.names import ENGINES
from hil.evaluation.signals import Signals, signals_from_records, signals_from_rows
from hil.scenarios.scenario import Scenario, with_safety
from plant_emulator import kernel
from plant_emulator.disturbance import bounded_disturbance
from plant_emulator.formation import change_steps
from plant_emulator.stepper import DrillstringStepper
from plant_emulator.top_drive import initial_state


def ideal_actuator() -> SafetySettings:
    """No command limiter: limits no command reaches (the paper's ideal velocity source)."""
    return SafetySettings.unchecked(
        min_speed=-1e300, max_speed=1e300, max_acceleration=1e300, drive_rating_rad_s=1e300
    )


@dataclass(frozen=True)
class EngineOptions:
    """How an engine runs a scenario, beyond what the scenario says of the rig:
    ``engine`` (``compiled`` or ``runtime``); ``derivative``, how the compiled engine takes
    z'(t - tau) from the plant's grid (:data:`~hil.engines.fast_loop.DERIVATIVE_MODES`;
    any but ``centered`` reads the plant's history);
    ``every_step``, the compiled law commanding at every plant step instead of the
    scenario's rate (the paper's figures); ``ideal_actuator``, no command limiter;
    ``exact_sensing``, the compiled law reading the plant's own bit-speed history (an
    oracle no rig has: the paper's figures) instead of the sensing path the scenario gives
    it (:mod:`~hil.engines.sensing`: its MWD link, surface observer or both)."""

    engine: str = "compiled"
    derivative: str = "centered"
    every_step: bool = False
    ideal_actuator: bool = False
    exact_sensing: bool = False

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"engine must be one of {ENGINES}, got {self.engine!r}")
        if self.derivative not in DERIVATIVE_MODES:
            raise ValueError(
                f"derivative must be one of {tuple(DERIVATIVE_MODES)}, got {self.derivative!r}"
            )
        if self.engine == "runtime" and (
            self.derivative != "centered" or self.every_step or self.exact_sensing
        ):
            raise ValueError("the runtime engine takes z'(t - tau) from its delay line's fit")


CHUNK_STEPS = 1 << 15  # plant steps a compiled call advances (about a minute)


def simulate(
    scenario: Scenario,
    options: EngineOptions | None = None,
    stepper: DrillstringStepper | None = None,
) -> Signals:
    """Run ``scenario`` from the engagement of the bit at t = 0, every plant step kept (for
    a run of hours, :func:`simulate_blocks` streams instead).  A prepared ``stepper`` (for
    instance one given an initial history) replaces the default start (compiled only)."""
    options = options or EngineOptions()
    if options.ideal_actuator:
        scenario = with_safety(scenario, ideal_actuator())
    if options.engine == "runtime" and not scenario.open_loop:
        if stepper is not None:
            raise ValueError("a prepared stepper needs the compiled engine")
        from hil.engines.virtual_loop import run_virtual

        return signals_from_records(run_virtual(scenario).records)
    step, blocks = simulate_blocks(scenario, options, stepper)
    return signals_from_rows(step, np.vstack([b.copy() for b in blocks]))


def simulate_blocks(
    scenario: Scenario,
    options: EngineOptions | None = None,
    stepper: DrillstringStepper | None = None,
) -> tuple[float, Iterator[np.ndarray]]:
    """The plant step and the run's output rows block by block (compiled engine): the
    first block starts with the row at t = 0; a block is only valid until the next one
    is asked for (one buffer serves them all), so memory does not grow with the run."""
    options = options or EngineOptions()
    if options.ideal_actuator:
        scenario = with_safety(scenario, ideal_actuator())
    if scenario.plant.drawworks.enabled:
        raise ValueError(
            "drawworks.enabled: the compiled engine holds the weight on bit constant; "
            "run this scenario on the runtime engine (--engine runtime)"
        )
    if stepper is None:
        stepper = DrillstringStepper(scenario.well, scenario.omega0, scenario.plant.loop.max_step_s)
    step = stepper.grid.step
    n_steps = math.ceil(scenario.duration_s / step)
    law = None
    if not scenario.open_loop or scenario.plant.top_drive.inertial:
        law = LawRun(stepper, scenario, options)
    return step, _blocks(stepper, scenario, n_steps, law)


def _blocks(
    stepper: DrillstringStepper, scenario: Scenario, n_steps: int, law: LawRun | None
) -> Iterator[np.ndarray]:
    """Blocks computed one ahead on a worker thread (the compiled loops release the GIL),
    so the caller's work on a block overlaps the next block's steps; two buffers take
    turns."""
    step = stepper.grid.step
    chunk = CHUNK_STEPS if law is None else law.every * math.ceil(CHUNK_STEPS / law.every)
    run = scenario.plant.scenario
    disturbance = (
        bounded_disturbance(n_steps, step, run.disturbance, run.seed)
        if run.disturbance > 0.0
        else None
    )
    quiet = np.zeros(chunk)
    omega = np.full(chunk, run.omega0)
    buffers = [np.empty((chunk + 1, kernel.N_OUT)) for _ in range(2)]
    buffers[0][0] = stepper.current_row()
    starts = list(range(0, n_steps, chunk))

    changes = change_steps(scenario.plant.formation, scenario.well, step)

    def compute(i: int) -> np.ndarray:
        start = starts[i]
        count = min(chunk, n_steps - start)
        rows = buffers[i % 2][1 : 1 + count]
        dist = quiet[:count] if disturbance is None else disturbance[start : start + count]
        done = 0
        while done < count:
            while changes and changes[0][0] <= start + done + 1:
                stepper.change_bit(changes.pop(0)[1])
            n = count - done if not changes else min(count - done, changes[0][0] - 1 - start - done)
            part = slice(done, done + n)
            if law is None:
                stepper.run_into(omega[:n], dist[part], rows[part])
            else:
                law.advance(dist[part], rows[part])
            done += n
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
    """A scenario's law, compiled into the plant's loop, advanced block by block; the open
    loop on a top drive with inertia is the stiff law holding Omega0.  The law reads the
    bit speed its own delay estimate back through the scenario's sensing path, or, with
    ``exact_sensing``, from the plant's history (the grid step nearest to it)."""

    def __init__(self, stepper: DrillstringStepper, scenario: Scenario, options: EngineOptions):
        safety = scenario.controller.safety
        if scenario.open_loop:  # the drive's own speed loop holds Omega0
            scenario = scenario.with_tables({"law": {"mode": "stiff", "setpoint": scenario.omega0}})
            scenario = with_safety(scenario, safety)
        self.law = scenario.law(safety)
        self.loop = compiled_loop(type(self.law))
        self.stepper = stepper
        step = stepper.grid.step
        self.derivative = DERIVATIVE_MODES[options.derivative]
        self.lag_steps = max(2, round(self.law.context.delay / step))
        if self.lag_steps + 2 > stepper.grid.steps_per_round_trip:
            raise ValueError(
                f"law.well: the law's delay estimate {self.law.context.delay:.4g} s is twice "
                f"the string's {stepper.well.constants().tau:.4g} s or more: an estimate this "
                "far from the plant is refused"
            )
        rate = scenario.rate_hz
        self.every = 1 if options.every_step else max(1, round(1.0 / (rate * step)))
        self.drive = scenario.plant.top_drive.params()
        self.drive_state = initial_state(stepper.current_row()[kernel.O_OMEGA])
        self.carry = np.zeros(4)  # last command, engaged, fallen back, the drive's speed
        self.carry[3] = stepper.current_row()[kernel.O_OMEGA]
        fallback = (
            safety.fallback_speed if safety.fallback_speed >= 0 else self.law.fallback_speed()
        )
        fallback = min(max(fallback, safety.min_speed), safety.max_speed)
        actuator = scenario.plant.actuator
        ramp = 0.0 if options.ideal_actuator else actuator.max_acceleration
        self.limits = np.array(
            [
                safety.min_speed,
                safety.max_speed,
                safety.max_acceleration,
                fallback,
                actuator.min_speed,
                actuator.max_speed,
                ramp,
            ]
        )
        settings = scenario.controller.law
        exact = options.exact_sensing or options.derivative != "centered"
        exact = exact or scenario.open_loop or not self.law.reads_bit_speed
        self.sensing = "exact" if exact else settings.sensing
        self.sp = sensing.path_params(
            self.sensing,
            settings,
            safety,
            scenario.plant.mwd,
            scenario.plant.surface,
            settings.observer_impedance(self.law.context.well),
            1.0 / rate,
        )
        self.ss, self.rings, self.meta = sensing.new_state(sensing.capacity(self.sp, step))

    def advance(self, disturbance: np.ndarray, out: np.ndarray) -> None:
        s = self.stepper
        self.loop(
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
            self.sp,
            self.ss,
            self.rings,
            self.meta,
        )
        if out.shape[0]:
            s.note_row(out[-1])
