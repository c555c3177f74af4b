"""The simulation-based refinement: the replay's cycle statistics matched to the log's.

Starting from the values read off the log, the motor speed Omega0 and the static friction
mu_sb (the two that set the mean bit speed and the stick-slip's amplitude, which the
slip-phase fit sees least well: mu_sb is extrapolated to z = 0), and, for a lumped string
identified from its bit and top speeds alone, its stiffness (through J) and the top's
coupling c_a (a lab motor's torque-speed line), are moved, within ``REFINE_SPAN`` of their
start and the well loader's ranges, by Nelder-Mead (:func:`scipy.optimize.minimize`,
deterministic from its start; ``MAX_EVALUATIONS`` replays per value moved) to minimise

    sum over period, peak, mean bit speed, torque mean and spread of ((replay - log) / log)^2
    + (stick fraction of the replay - of the log)^2

over the fit window.  The log's statistics scatter from one stretch of it to the next:
the loss between the two halves of the fit window is that scatter, and a start whose loss
is within ``SCATTER_FACTOR`` of it is kept as it is (the refinement would fit the scatter),
unless the refinement is asked for ``always``.
A refinement that does not lower the loss keeps the start.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.calibration.cleaning import CleanLog
from hil.calibration.cycles import COMPARED, cycle_stats, relative_errors
from hil.calibration.replay import replay_stats
from rigkit.well import Well, WellError, well_value, with_keys

REFINE_SPAN = 0.25
SCATTER_FACTOR = 2.0
MAX_EVALUATIONS = 20  # replays per refined value


@dataclass(frozen=True)
class Refinement:
    well: Well
    omega0: float
    loss_start: float
    loss: float
    evaluations: int
    scatter: float

    @property
    def moved(self) -> bool:
        return self.loss < self.loss_start


def stats_loss(replay: dict[str, Any], log: dict[str, Any]) -> float:
    errors = relative_errors(replay, log)
    return float(sum(e**2 for k in COMPARED if (e := errors.get(k)) is not None))


def refine(
    cleaned: CleanLog,
    well: Well,
    omega0: float,
    window: tuple[float, float],
    keys: Sequence[str],
    progress: Callable[[str], None] = lambda _: None,
    always: bool = False,
) -> Refinement:
    """The refined well and Omega0 (see the module's docstring); ``keys`` the well keys
    refined beside Omega0."""
    from scipy.optimize import minimize

    target = cycle_stats(cleaned, window)
    start = np.array([omega0, *(well_value(well, key) for key in keys)])
    evaluations = 0

    def candidate(x: np.ndarray) -> tuple[Well, float] | None:
        factors = 1.0 + np.clip(x, -REFINE_SPAN, REFINE_SPAN)
        values = start * factors
        try:
            changed = with_keys(well, dict(zip(keys, (float(v) for v in values[1:]), strict=True)))
        except WellError:
            return None
        return changed, float(values[0])

    def loss(x: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        made = candidate(x)
        if made is None:
            return 1e6
        try:
            stats, _ = replay_stats(cleaned, made[0], made[1], window)
        except ValueError:
            return 1e6
        value = stats_loss(stats, target)
        progress(f"refinement replay {evaluations}: loss {value:.4g}")
        return value

    x0 = np.zeros(start.size)
    loss_start = loss(x0)
    a, b = window
    middle = 0.5 * (a + b)
    try:
        scatter = stats_loss(cycle_stats(cleaned, (a, middle)), cycle_stats(cleaned, (middle, b)))
    except ValueError:
        scatter = 0.0
    if not always and loss_start <= SCATTER_FACTOR * scatter:
        return Refinement(well, omega0, loss_start, loss_start, evaluations, scatter)
    result = minimize(
        loss,
        x0,
        method="Nelder-Mead",
        options={
            "maxfev": MAX_EVALUATIONS * start.size,
            "initial_simplex": _simplex(start.size),
            "xatol": 1e-3,
            "fatol": 1e-5,
        },
    )
    best = candidate(result.x) if result.fun < loss_start else None
    if best is None:
        return Refinement(well, omega0, loss_start, loss_start, evaluations, scatter)
    return Refinement(best[0], best[1], loss_start, float(result.fun), evaluations, scatter)


def _simplex(n: int) -> np.ndarray:
    simplex = np.zeros((n + 1, n))
    for i in range(n):
        simplex[i + 1, i] = 0.05
    return simplex
