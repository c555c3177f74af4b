"""The product's Python API in one name, for notebooks: ``import stickslip as ss``.

Values are SI throughout (rad/s, N m, N, m, s).  A run is a :class:`Scenario` (read from
a TOML file by :func:`load_scenario`, built for a study by :func:`engagement`); every
engine runs it: :func:`simulate` offline (``EngineOptions(engine="compiled" | "runtime")``),
:func:`run_virtual` (both services in one process, in virtual time, with their
statistics), :func:`run_hil` (the services as processes).  The names are imported when
first used, so ``import stickslip`` is quick.  docs/api.md has the table and an example.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_WHERE = {
    "Well": "rigkit.well",
    "default_well": "rigkit.well",
    "load_well": "rigkit.well",
    "first_torsional_mode": "rigkit.well",
    "Scenario": "hil.scenarios.scenario",
    "engagement": "hil.scenarios.scenario",
    "load_scenario": "hil.scenarios.scenario",
    "scenario_from_mapping": "hil.scenarios.scenario",
    "EngineOptions": "hil.engines.simulate",
    "simulate": "hil.engines.simulate",
    "streamed_run": "hil.engines.streamed",
    "run_virtual": "hil.engines.virtual_loop",
    "run_hil": "hil.harness.session",
    "Signals": "hil.evaluation.signals",
    "run_metrics": "hil.evaluation.metrics",
    "run_compare": "hil.studies.compare",
    "read_rrd": "hil.review.rrd",
    "run_table": "hil.review.table",
    "plot_trace": "hil.plots.runs",
    "LAWS": "controller.laws",
}

__all__ = [
    "LAWS",
    "EngineOptions",
    "Scenario",
    "Signals",
    "Well",
    "default_well",
    "engagement",
    "first_torsional_mode",
    "load_scenario",
    "load_well",
    "plot_trace",
    "read_rrd",
    "run_compare",
    "run_hil",
    "run_metrics",
    "run_table",
    "run_virtual",
    "scenario_from_mapping",
    "simulate",
    "streamed_run",
]

if TYPE_CHECKING:
    from controller.laws import LAWS
    from hil.engines.simulate import EngineOptions, simulate
    from hil.engines.streamed import streamed_run
    from hil.engines.virtual_loop import run_virtual
    from hil.evaluation.metrics import run_metrics
    from hil.evaluation.signals import Signals
    from hil.harness.session import run_hil
    from hil.plots.runs import plot_trace
    from hil.review.rrd import read_rrd
    from hil.review.table import run_table
    from hil.scenarios.scenario import Scenario, engagement, load_scenario, scenario_from_mapping
    from hil.studies.compare import run_compare
    from rigkit.well import Well, default_well, first_torsional_mode, load_well


def __getattr__(name: str) -> Any:
    try:
        module = _WHERE[name]
    except KeyError:
        raise AttributeError(f"module 'stickslip' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
