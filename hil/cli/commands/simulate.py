"""``stickslip simulate``: one run in virtual time, offline (a case from flags, or a
scenario: the offline twin of ``hil run``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.cli.args import (
    add_law,
    add_units,
    add_well,
    finite_float,
    output_file,
    tuning_flags,
)
from hil.cli.output import write_csv, write_json
from hil.cli.registry import Command
from hil.engines.names import OPEN_LOOP
from hil.units import UNITS

if TYPE_CHECKING:
    from hil.engines.simulate import EngineOptions
    from hil.evaluation.signals import Signals
    from hil.scenarios.scenario import Scenario
    from rigkit.well import Well  # the engines load numba and scipy: imported when the command runs

DEFAULT_RATE_HZ = 200.0


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--omega0",
        type=finite_float,
        default=None,
        help="top-drive speed at engagement [rad/s; rpm with --units field]",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="NAME_OR_FILE",
        help="run a HIL scenario in-process instead (virtual time, the controller's runtime, "
        "the scenario's [mwd] link and profile): the offline twin of `hil run`",
    )
    add_law(p, default="none", engine="runtime")
    p.add_argument("--duration", type=finite_float, default=30.0, help="simulated seconds")
    p.add_argument("--disturbance", type=finite_float, default=0.0, help="bound W on |omega|")
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbance")
    p.add_argument(
        "--derivative",
        choices=("centered", "backward", "exact"),
        default="centered",
        help="how the compiled engine takes z'(t - tau) from the plant grid",
    )
    p.add_argument("--max-step", type=finite_float, default=1e-3, help="largest plant step [s]")
    p.add_argument("--window", type=finite_float, default=None, help="metrics window [s]")
    p.add_argument(
        "--csv", type=output_file, default=None, help="signals as CSV (SI; a stride on long runs)"
    )
    p.add_argument(
        "--summary", type=output_file, default=None, help="summary JSON (default: stdout)"
    )
    p.add_argument("--plot", type=output_file, default=None, help="PNG of the run")
    add_units(p)
    add_well(p)
    p.add_argument(
        "--law-well",
        type=Path,
        default=None,
        help="the well the law is told (its estimate; default: --well, the rig's own)",
    )


def scenario_from_flags(
    args: argparse.Namespace, omega0: float, well: Well
) -> tuple[Scenario, EngineOptions]:
    """The run the law flags describe, engaging at ``omega0`` (in the ``--units``), and
    how the engine runs it."""
    from hil.engines.simulate import EngineOptions
    from hil.scenarios.scenario import engagement

    units = UNITS[getattr(args, "units", "si")]
    law_well = _load_well(args.law_well) if getattr(args, "law_well", None) else well
    scenario = engagement(
        units.si("speed", omega0),
        args.controller,
        setpoint=None if args.setpoint is None else units.si("speed", args.setpoint),
        duration_s=args.duration,
        tuning=tuning_flags(args),
        well=well,
        law_well=law_well,
        rate_hz=args.rate_hz or DEFAULT_RATE_HZ,
        tables={
            "scenario": {
                "disturbance": args.disturbance,
                "seed": getattr(args, "seed", 0),
                **({"well": str(args.well)} if getattr(args, "well", None) else {}),
            },
            "loop": {"max_step_s": getattr(args, "max_step", 1e-3)},
            **({"law": {"well": str(args.law_well)}} if getattr(args, "law_well", None) else {}),
        },
        name="simulate",
    )
    options = EngineOptions(
        engine=args.engine,
        derivative=getattr(args, "derivative", "centered"),
        every_step=args.engine == "compiled" and args.rate_hz is None,
        ideal_actuator=args.ideal_actuator,
    )
    return scenario, options


def run_simulate(
    scenario: Scenario,
    options: EngineOptions,
    window: float | None,
    csv_path: Path | None,
    summary_path: Path | None,
    plot_path: Path | None,
    units_name: str = "si",
) -> dict[str, Any]:
    keep = csv_path is not None or plot_path is not None
    stride = 1
    controller = OPEN_LOOP if scenario.open_loop else scenario.controller.law.mode
    if options.engine == "runtime" and not scenario.open_loop:
        from hil.engines.simulate import simulate
        from hil.evaluation.metrics import run_metrics

        trace: Signals | None = simulate(scenario, options)
        assert trace is not None
        summary = run_metrics(
            trace.t,
            trace.bit_speed,
            trace.axial_y,
            trace.surface_torque,
            scenario.setpoint,
            window,
        )
    else:  # streamed: memory does not grow with the simulated time
        from hil.engines.streamed import streamed_run

        summary, trace, stride = streamed_run(scenario, window, keep, options)
    summary["omega0"] = scenario.omega0
    summary["controller"] = controller
    summary["setpoint"] = scenario.setpoint
    if not scenario.open_loop:
        summary["engine"] = options.engine
        summary.update(scenario.described_wells())
    if stride > 1:
        summary["signals_every_steps"] = stride  # the CSV and plot keep one step in this many
    if csv_path is not None and trace is not None:
        write_csv(trace, csv_path)
    if plot_path is not None and trace is not None:
        from hil.plots.runs import plot_trace

        units = UNITS[units_name]
        omega0 = units.show("speed", scenario.omega0)
        plot_trace(
            trace,
            plot_path,
            f"Omega0 = {omega0:g} {units.label('speed')}, controller {controller}",
            setpoint=scenario.setpoint,
            units=units,
        )
    write_json(summary, summary_path)
    return summary


def _simulate_scenario(args: argparse.Namespace) -> None:
    from hil.engines.virtual_loop import run_virtual
    from hil.scenarios.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    run = run_virtual(scenario)
    summary = run.summary
    if args.csv is not None:
        from hil.evaluation.signals import signals_from_records

        write_csv(signals_from_records(run.records), args.csv)
    write_json(summary, args.summary)


def run(args: argparse.Namespace, well: Well) -> None:
    if args.scenario is not None:
        _simulate_scenario(args)
        return
    if args.omega0 is None:
        raise ValueError("simulate: --omega0 or --scenario is required")
    scenario, options = scenario_from_flags(args, args.omega0, well)
    run_simulate(scenario, options, args.window, args.csv, args.summary, args.plot, args.units)


COMMAND = Command("simulate", "in-process run in virtual time", arguments, run)


def _load_well(path: object) -> Well:
    from rigkit.well import load_well

    return load_well(path)  # type: ignore[arg-type]
