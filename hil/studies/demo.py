"""The main job: a closed-loop HIL demo on the embedded defaults.

The ``demo`` scenario (the paper's well unless ``well_path`` names another, top drive
engaging at 10 rad/s, where the open loop stick-slips) runs as real processes over
virtual CAN in lockstep; every part of it (the plant's string, the law's tau, the open
loop, the figures) runs on that one well.  The run directory gets both ``.rrd`` files,
``summary.json`` (with the open loop at the same setpoint for comparison, and
``"well": {"path", "tau"}``), a PNG of the run and the paper's figures 2-7.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from hil.engines.simulate import simulate
from hil.evaluation.metrics import summarize
from hil.evaluation.signals import Signals
from hil.harness.session import run_hil
from hil.plots.runs import plot_trace
from hil.review.rrd import read_rrd
from hil.scenarios.scenario import load_scenario
from hil.studies.figures import write_paper_figures
from rigkit.well import DEFAULT_WELL_RESOURCE, Well

DEMO_SCENARIO = "demo"
FIGURE_DURATION_S = 40.0


def run_demo(well: Well, out: Path, well_path: Path | None = None) -> dict[str, Any]:
    """The demo on ``well`` (read from ``well_path``; None: the paper's table)."""
    scenario = load_scenario(DEMO_SCENARIO)
    if well_path is not None:  # the services run in the run folder: an absolute path
        path = str(well_path.resolve())  # the rig's own string: the law is told it too
        scenario = scenario.with_tables({"scenario": {"well": path}, "law": {"well": path}})
    summary = run_hil(scenario, "can", out)
    default = resources.files("rigkit").joinpath(DEFAULT_WELL_RESOURCE)
    summary["well"] = {
        "path": str(default if well_path is None else well_path.resolve()),
        "tau": well.constants().tau,
    }
    omega0 = scenario.omega0
    open_loop = simulate(scenario.with_tables({"law": {"mode": "none"}}))
    summary["open_loop_reference"] = {
        "omega0": omega0,
        **summarize(open_loop.t, open_loop.bit_speed, open_loop.axial_y),
    }
    data = np.load(out / "plant_trace.npz")
    closed = Signals(
        t=data["t"],
        bit_speed=data["bit_speed"],
        top_drive_speed=data["top_drive_speed"],
        torque_on_bit=data["torque_on_bit"],
        axial_y=data["axial_y"],
        surface_speed=data["surface_speed"],
        surface_torque=data["surface_torque"],
        stuck=data["bit_speed"] == 0.0,
    )
    setpoint = scenario.setpoint
    events = read_rrd(out / "controller.rrd").events
    plot_trace(
        closed,
        out / "demo_closed_loop.png",
        f"HIL demo: product controller, engaged at {omega0:g} rad/s, asked for {setpoint:g} "
        f"rad/s at the bit ({summary['stuck_s']:.1f} s stuck after the engagement)",
        setpoint=setpoint,
        events=[(t_ns * 1e-9, text) for t_ns, _, _, text in events],
    )
    plot_trace(
        open_loop,
        out / "demo_open_loop.png",
        f"Open loop, Omega0 = {omega0:g} rad/s: stick-slip",
        setpoint=omega0,
    )
    write_paper_figures(well, out / "paper_figures", FIGURE_DURATION_S)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
