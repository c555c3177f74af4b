"""``stickslip map``: where a controller holds, over surface speed x weight on bit (and
any well parameter): a grid of offline runs, one metrics row a cell.

Each cell engages the bit with the top drive at ``omega0`` and asks the controller for
``omega0`` at the bit (open loop ``none``: the top drive holds ``omega0``), on the well
with the cell's weight on bit and parameters; the law stays tuned on the study's well, as
it would be on a rig that does not know the change.  Metrics (:mod:`hil.evaluation.metrics`)
over the last half of ``duration_s``.  Runs on the compiled engine (laws on the bit speed
at 200 Hz, on surface signals every 10 ms, as in ``compare``).

``map.json``: ``{"axes": {name: [values]}, "cells": [{axis values..., "stick_fraction",
"ssi", "bit_speed_mean", "bit_speed_error", ...}], "estimated_floor": [[WOB, floor]...],
...}``, SI throughout (``estimated_floor``: the boundary the controller shows, drawn
dashed over the measured one on an ``omega0`` x ``wob`` map); ``map.parquet``
the same cells as a table; heat maps of stick fraction, SSI and error as PNGs.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.engines.names import OPEN_LOOP, controller_names
from hil.engines.simulate import simulate
from hil.evaluation.metrics import run_metrics
from hil.scenarios.scenario import Scenario, engagement
from hil.studies.compare import MWD_RATE_HZ, SURFACE, control_rate_hz
from hil.studies.study import finite_or_none
from rigkit.well import NUMERIC_FIELDS, Well

AXIS_KEYS = ("omega0", "wob")
RUN_KEYS = ("disturbance",)
MAX_AXIS_POINTS = 1000
MAX_CELLS = 1_000_000
CELL_METRICS = (
    "stick_fraction",
    "ssi",
    "bit_speed_mean",
    "bit_speed_error",
    "peak_surface_torque",
    "stuck_s",
    "stick_slip",
)
WELL_KEYS = NUMERIC_FIELDS
AXIS_UNITS = {"omega0": "rad/s", "wob": "N", "disturbance": "rad/s^2"}
WELL_UNITS = {
    "length_m": "m",
    "inertia_per_length_kg_m": "kg m",
    "polar_moment_m4": "m^4",
    "shear_modulus_pa": "Pa",
    "top_damping_n_m_s": "N m s",
    "bha_inertia_kg_m2": "kg m^2",
    "bit_radius_m": "m",
    "weight_on_bit_n": "N",
    "bit_viscous_damping_n_m_s": "N m s",
    "stribeck_velocity_rad_s": "rad/s",
    "axial_mass_kg": "kg",
    "axial_damping_kg_s": "kg/s",
    "axial_stiffness_kg_s2": "kg/s^2",
    "bit_geometry_per_m": "1/m",
    "rate_of_penetration_m_s": "m/s",
}


def param_keys() -> tuple[str, ...]:
    """What ``--param`` may vary: every well field (SI, named with its unit) and the run's
    disturbance bound."""
    return (*WELL_KEYS, *RUN_KEYS)


def parse_range(flag: str, text: str) -> np.ndarray:
    """``A:B:N``: N values from A to B (both in), or one value ``A``."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            values = [float(parts[0])]
        elif len(parts) == 3:
            count = int(parts[2])
            if not 1 <= count <= MAX_AXIS_POINTS:
                raise ValueError(f"N must lie in [1, {MAX_AXIS_POINTS}], got {count}")
            values = list(np.linspace(float(parts[0]), float(parts[1]), count))
        else:
            raise ValueError("expected A:B:N or one value")
    except ValueError as exc:
        raise ValueError(f"{flag} {text!r}: {exc}") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{flag} {text!r}: values must be finite")
    return np.array(values)


@dataclass(frozen=True)
class MapSpec:
    """A map: the controller, its tuning, the axes (SI) and the runs' length."""

    controller: str
    axes: dict[str, list[float]]
    duration_s: float = 30.0
    tuning: dict[str, Any] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.controller not in controller_names():
            raise ValueError(
                f"--controller: unknown {self.controller!r}; known: {', '.join(controller_names())}"
            )
        for name, values in self.axes.items():
            if name not in (*AXIS_KEYS, *param_keys()):
                raise ValueError(
                    f"--param {name}: unknown parameter; known: {', '.join(param_keys())}"
                )
            if not values:
                raise ValueError(f"axis {name}: no values")
        if not (math.isfinite(self.duration_s) and 1.0 <= self.duration_s <= 3600.0):
            raise ValueError(f"--duration must lie in [1, 3600] s, got {self.duration_s!r}")
        if math.prod(len(v) for v in self.axes.values()) > MAX_CELLS:
            raise ValueError(f"the map has more than {MAX_CELLS} cells")

    def cells(self) -> list[dict[str, float]]:
        names = list(self.axes)
        return [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(self.axes[n] for n in names))
        ]

    def as_dict(self) -> dict[str, Any]:
        return {
            "controller": self.controller,
            "axes": self.axes,
            "duration_s": self.duration_s,
            "tuning": self.tuning or {},
            "seed": self.seed,
        }


def cell_scenario(well: Well, spec: dict[str, Any], cell: dict[str, float]) -> Scenario:
    """The run of one cell: the cell's plant, the law told the nominal ``well``."""
    changes = {k: v for k, v in cell.items() if k in WELL_KEYS}
    if "wob" in cell:
        changes["weight_on_bit_n"] = cell["wob"]
    controller = spec["controller"]
    tables: dict[str, Any] = {
        "scenario": {
            "disturbance": cell.get("disturbance", spec.get("disturbance", 0.0)),
            "seed": int(cell.get("seed", spec.get("seed", 0))),
        }
    }
    if controller != OPEN_LOOP:  # the signals a rig has: the surface's
        tables.update(law={"sensing": SURFACE}, mwd={"profile": "none"})
    return engagement(
        cell.get("omega0", spec.get("omega0", 10.0)),
        controller,
        setpoint=spec.get("setpoint"),
        duration_s=spec["duration_s"],
        tuning=spec.get("tuning") or {},
        well=well.with_changes(**changes),
        law_well=well,
        rate_hz=MWD_RATE_HZ if controller == OPEN_LOOP else control_rate_hz(controller),
        tables=tables,
        name="cell",
    )


def run_cell(well: Well, job: dict[str, Any]) -> dict[str, Any]:
    """One cell's metrics (the study runner's cell function; ``job`` = spec + cell)."""
    scenario = cell_scenario(well, job["spec"], job["cell"])
    trace = simulate(scenario)
    metrics = run_metrics(
        trace.t, trace.bit_speed, trace.axial_y, trace.surface_torque, scenario.setpoint
    )
    cell = job["cell"]
    row: dict[str, Any] = dict(cell)
    for key in CELL_METRICS:
        row[key] = finite_or_none(metrics.get(key))
    return row


def estimated_floor(well: Well, spec: MapSpec) -> list[list[float]]:
    """The stick-slip boundary the controller shows over the map's WOB: [WOB [N], floor
    [rad/s]] on the friction it knows, the told well's shape at the WOB the rig reads
    (:mod:`controller.friction_map` measures the level, not the shape, at one speed)."""
    from controller.floor import at_weight_on_bit, stick_slip_floor, told_friction

    told, impedance = told_friction(well), well.constants().impedance
    wobs = spec.axes.get("wob") or [well.weight_on_bit_n]
    return [[w, stick_slip_floor(at_weight_on_bit(told, w), impedance)] for w in wobs]


def map_document(
    spec: MapSpec, rows: list[dict[str, Any]], well_path: str, well: Well
) -> dict[str, Any]:
    """The ``map.json`` contract."""
    return {
        "axes": spec.axes,
        "units": {name: AXIS_UNITS.get(name, _field_unit(name)) for name in spec.axes},
        "controller": spec.controller,
        "tuning": spec.tuning or {},
        "duration_s": spec.duration_s,
        "metrics_window": "last half of each run",
        "well": well_path,
        "law_well": well_path,  # every cell's law is told the nominal well
        "sensing": SURFACE,
        "estimated_floor": estimated_floor(well, spec),
        "cells": rows,
    }


def _field_unit(name: str) -> str:
    return WELL_UNITS.get(name, "-")
