"""The paper's figures 2-7: open and closed loop (26) at Omega0 = 10 and 40 rad/s."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hil.engines.simulate import EngineOptions, simulate
from hil.evaluation.metrics import METRIC_KEYS, summarize
from hil.evaluation.signals import Signals
from hil.plots.runs import plot_pair
from hil.scenarios.scenario import engagement
from rigkit.well import Well

SETPOINTS = (10.0, 40.0)
FIGURES = (
    ("fig2_bit_speed_open_loop.png", "none", "bit_speed", "Fig. 2: bit speed, open loop"),
    ("fig3_torque_open_loop.png", "none", "torque_on_bit", "Fig. 3: torque on bit, open loop"),
    ("fig4_axial_open_loop.png", "none", "axial_y", "Fig. 4: axial y = Y - ROP t, open loop"),
    ("fig5_bit_speed_closed_loop.png", "paper", "bit_speed", "Fig. 5: bit speed, law (26)"),
    ("fig6_torque_closed_loop.png", "paper", "torque_on_bit", "Fig. 6: torque on bit, law (26)"),
    ("fig7_axial_closed_loop.png", "paper", "axial_y", "Fig. 7: axial y, law (26)"),
)


def write_paper_figures(well: Well, out: Path, duration: float) -> dict[str, Any]:
    """Write the six PNGs, ``metrics.json`` and ``metrics.md`` into ``out``; return the table."""
    # the paper's own loop: the law on the plant's exact history, commanding every step
    paper = EngineOptions(every_step=True, ideal_actuator=True, exact_sensing=True)
    traces: dict[tuple[str, float], Signals] = {
        (controller, omega0): simulate(
            engagement(omega0, controller, duration_s=duration, well=well), paper
        )
        for controller in ("none", "paper")
        for omega0 in SETPOINTS
    }
    out.mkdir(parents=True, exist_ok=True)
    labels = tuple(f"({tag}) Omega0 = {w:g} rad/s" for tag, w in zip("ab", SETPOINTS, strict=True))
    for filename, controller, signal, title in FIGURES:
        left, right = (traces[(controller, w)] for w in SETPOINTS)
        plot_pair(left, right, signal, out / filename, title, (labels[0], labels[1]))
    table = {
        f"{controller}@{omega0:g}": summarize(trace.t, trace.bit_speed, trace.axial_y)
        for (controller, omega0), trace in traces.items()
    }
    (out / "metrics.json").write_text(json.dumps(table, indent=2) + "\n")
    (out / "metrics.md").write_text(_markdown(table, duration))
    return table


def _markdown(table: dict[str, dict[str, Any]], duration: float) -> str:
    keys = tuple(k for k in METRIC_KEYS if k != "window_s")
    lines = [
        f"Metrics over the last half of {duration:g} s runs (controller@Omega0).",
        "",
        "| run | " + " | ".join(keys) + " |",
        "|---" * (len(keys) + 1) + "|",
    ]
    for run, metrics in table.items():
        cells = [_fmt(metrics[k]) for k in keys]
        lines.append(f"| {run} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _fmt(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    return f"{value:.4g}"
