"""The ``map`` and ``montecarlo`` commands: flags in the user's units to a study, the study
to its files (JSON, Parquet, PNG)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hil.studies.montecarlo import MonteCarloSpec, summary
from hil.studies.stick_slip_map import (
    MapSpec,
    cell_scenario,
    map_document,
    parse_range,
    run_cell,
)
from hil.studies.study import StudyStore, run_study
from hil.units import Units
from rigkit.well import Well

MAP_DEFAULT_OMEGA0 = "2:20:40"  # rad/s (the stick-slip region of the paper's well and beyond)
MAP_DEFAULT_WOB = (0.5, 1.5, 40)  # times the well's weight on bit


def map_axes(
    well: Well, omega0: str | None, wob: str | None, params: list[str], units: Units
) -> dict[str, list[float]]:
    """The map's axes in SI: ``--omega0`` in the speed unit, ``--wob`` in the force unit,
    ``--param KEY=A:B:N`` in the parameter's own SI unit."""
    axes: dict[str, list[float]] = {}
    speed_text = omega0 if omega0 is not None else MAP_DEFAULT_OMEGA0
    speeds = parse_range("--omega0", speed_text)
    if omega0 is not None:
        speeds = speeds / units.speed[1]
    axes["omega0"] = [float(v) for v in speeds]
    if wob is None:
        low, high, n = MAP_DEFAULT_WOB
        nominal = well.weight_on_bit_n
        axes["wob"] = [
            float(v) for v in parse_range("--wob", f"{low * nominal}:{high * nominal}:{n}")
        ]
    else:
        axes["wob"] = [float(v / units.force[1]) for v in parse_range("--wob", wob)]
    for text in params:
        key, sep, rng = text.partition("=")
        if not sep:
            raise ValueError(f"--param {text!r}: expected KEY=A:B:N")
        if key in axes:
            raise ValueError(f"--param {key}: given twice")
        axes[key] = [float(v) for v in parse_range(f"--param {key}", rng)]
    for name, values in axes.items():
        if name in ("omega0", "wob") and min(values) <= 0.0:
            raise ValueError(f"--{name}: values must be > 0, got {min(values):g}")
    return axes


def _checked_jobs(well: Well, spec: dict[str, Any], cells: list[dict[str, float]]) -> list[dict]:
    """Every cell's job, each checked (its well and run built) before any runs."""
    jobs = []
    for cell in cells:
        try:  # the law as it will run: a tuning outside its stable range fails here
            scenario = cell_scenario(well, spec, cell)
            if not scenario.open_loop:
                scenario.law()
        except ValueError as exc:
            raise ValueError(f"cell {_describe(cell)}: {exc}") from None
        jobs.append({"spec": spec, "cell": cell})
    return jobs


def _describe(cell: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in cell.items())


def run_map_command(
    well: Well,
    well_path: str,
    spec: MapSpec,
    out: Path,
    units: Units,
    workers: int | None,
    scheduler: str | None,
) -> dict[str, Any]:
    from hil.plots.maps import plot_map

    jobs = _checked_jobs(well, spec.as_dict(), spec.cells())
    identity = {**spec.as_dict(), "well": well_path}
    rows = run_study(StudyStore(out, "map", identity), jobs, run_cell, well, workers, scheduler)
    document = map_document(spec, rows, well_path, well)
    _write_tables(document, rows, out / "map")
    plots = plot_map(document, out, units)
    stick_free = sum(1 for row in rows if not row["stick_slip"])
    return {
        "map": str(out / "map.json"),
        "table": str(out / "map.parquet"),
        "plots": plots,
        "cells": len(rows),
        "stick_free_cells": stick_free,
    }


def run_montecarlo_command(
    well: Well,
    well_path: str,
    spec: MonteCarloSpec,
    out: Path,
    workers: int | None,
    scheduler: str | None,
) -> dict[str, Any]:
    jobs = _checked_jobs(well, spec.run_spec(), spec.draws(well))
    identity = {**spec.as_dict(), "well": well_path}
    store = StudyStore(out, "montecarlo", identity)
    rows = run_study(store, jobs, run_cell, well, workers, scheduler)
    document = {**summary(spec, rows), "well": well_path}
    _write_tables(document, rows, out / "montecarlo")
    return {k: v for k, v in document.items() if k != "cells"} | {
        "result": str(out / "montecarlo.json")
    }


def _write_tables(document: dict[str, Any], rows: list[dict[str, Any]], stem: Path) -> None:
    """``stem``.json (the document) and ``stem``.parquet (its rows as a table)."""
    import pandas as pd

    stem.with_suffix(".json").write_text(json.dumps(document, indent=1, allow_nan=False) + "\n")
    pd.DataFrame(rows).to_parquet(stem.with_suffix(".parquet"), index=False)
