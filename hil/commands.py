"""The commands of ``stickslip``: each takes the parsed flags and the well, runs, and
prints or writes its result (see :mod:`hil.cli` for the flags)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from controller.settings import parse_override
from controller.well import Well, load_well
from hil.cli import EXIT_CHECK_FAILED, finite_float
from hil.studies.names import DURATION_S, ENGAGEMENT_SPEED, OPEN_LOOP
from hil.units import UNITS

CSV_UNITS = {  # each CSV column is named with its unit, as config keys are
    "t": "s",
    "bit_speed": "rad_s",
    "top_drive_speed": "rad_s",
    "torque_on_bit": "n_m",
    "axial_y": "m",
    "surface_speed": "rad_s",
    "surface_torque": "n_m",
}

if TYPE_CHECKING:  # the study modules load numba and scipy: imported by the commands
    from hil.studies.simulate import Case, Signals


def write_json(data: Any, path: Path | None) -> None:
    text = json.dumps(data, indent=2, allow_nan=False)
    if path is None:
        print(text)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def write_csv(trace: Signals, path: Path) -> None:
    from hil.studies.simulate import TRACE_COLUMNS

    path.parent.mkdir(parents=True, exist_ok=True)
    columns = trace.columns()
    table = np.column_stack([columns[name] for name in TRACE_COLUMNS])
    header = ",".join(f"{name}_{CSV_UNITS[name]}" for name in TRACE_COLUMNS)
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.9g")


def run_constants(well: Well) -> dict[str, Any]:
    """The derived constants of (3) and (7), and their units."""
    constants = well.constants()
    return {**constants.as_dict(), "units": dict(constants.UNITS)}


def run_simulate(
    well: Well,
    scenario: Case,
    window: float | None,
    csv_path: Path | None,
    summary_path: Path | None,
    plot_path: Path | None,
    units_name: str = "si",
) -> dict[str, Any]:
    keep = csv_path is not None or plot_path is not None
    stride = 1
    if scenario.engine == "runtime" and scenario.controller != OPEN_LOOP:
        from hil.studies.metrics import run_metrics
        from hil.studies.simulate import simulate

        trace: Signals | None = simulate(well, scenario)
        assert trace is not None
        summary = run_metrics(
            trace.t,
            trace.bit_speed,
            trace.axial_y,
            trace.surface_torque,
            scenario.requested,
            window,
        )
    else:  # streamed: memory does not grow with the simulated time
        from hil.studies.streamed import streamed_run

        summary, trace, stride = streamed_run(well, scenario, window, keep)
    summary["omega0"] = scenario.omega0
    summary["controller"] = scenario.controller
    summary["setpoint"] = scenario.requested
    if scenario.controller != OPEN_LOOP:
        summary["engine"] = scenario.engine
    if stride > 1:
        summary["signals_every_steps"] = stride  # the CSV and plot keep one step in this many
    if csv_path is not None and trace is not None:
        write_csv(trace, csv_path)
    if plot_path is not None and trace is not None:
        from hil.studies.plots import plot_trace

        units = UNITS[units_name]
        omega0 = units.show("speed", scenario.omega0)
        plot_trace(
            trace,
            plot_path,
            f"Omega0 = {omega0:g} {units.label('speed')}, controller {scenario.controller}",
            setpoint=scenario.requested,
            units=units,
        )
    write_json(summary, summary_path)
    return summary


def _run_synthesis_command(args: argparse.Namespace, well: Well) -> dict[str, Any]:
    from hil.certify import commands as certify

    if args.command == "synthesize":
        if args.omega_bound <= 0.0 or args.sigma <= 0.0:
            raise ValueError("--sigma and --omega-bound must be > 0")
        return certify.run_synthesize(
            well,
            args.sigma,
            args.omega_bound,
            args.objective,
            args.out,
            args.strongly_stable,
            None if args.gains is None else (args.gains[0], args.gains[1]),
        )
    cert = certify.load_certificate(args.certificate, well)
    if args.command == "verify":
        return certify.run_verify(cert, args.mu, args.phi_norm)
    if args.command == "envelope":
        if args.trials < 1:
            raise ValueError(f"--trials must be >= 1, got {args.trials}")
        return certify.run_envelope(well, cert, args.omega0, args.trials, args.duration, args.seed)
    return certify.run_analyze(well, cert, args.omega0, args.derivative_filter)


def _run_hil_command(args: argparse.Namespace) -> Any:
    from hil.harness.library import scenario_catalogue

    if args.hil_command == "scenarios":
        catalogue = scenario_catalogue()
        if args.json:
            return [{"name": name, "description": text} for name, text in catalogue]
        width = max(len(name) for name, _ in catalogue)
        print("\n".join(f"{name:<{width}}  {text}" for name, text in catalogue))
        return None
    from hil.harness.scenario import load_scenario
    from hil.harness.session import run_hil

    scenario = load_scenario(args.scenario)
    overrides = None
    if args.hmi:
        from hil.harness.hmi import bench_hmi

        overrides, hmi = bench_hmi(args.out, users_file=args.hmi_users)
        login = f"user {hmi.user}, password {hmi.password}" if hmi.password else "your users"
        print(
            f"stickslip hil: OPC UA {hmi.opcua_url}, web HMI {hmi.web_url} ({login})",
            file=sys.stderr,
            flush=True,
        )
    return run_hil(scenario, args.transport, args.out, args.mode, args.duration, True, overrides)


def _run_review(args: argparse.Namespace) -> None:
    from hil.review.report import format_text, plot_dashboard, review

    units = UNITS[args.units]
    report, contents = review(*args.targets)
    if args.plot is not None:
        title = f"stickslip run {', '.join(report['recording_ids'])}"
        plot_dashboard(contents, args.plot, title, units, _requested(args.targets))
        report["plot"] = str(args.plot)
    if args.json:
        write_json(report, None)
    else:
        print(format_text(report, units))


def _requested(targets: Sequence[Path]) -> float | None:
    """The requested bit speed of a run directory (its controller.toml), if there is one."""
    import tomllib

    for target in targets:
        config = target / "controller.toml"
        if config.is_file():
            try:
                setpoint = tomllib.loads(config.read_text()).get("law", {}).get("setpoint")
            except (OSError, tomllib.TOMLDecodeError):
                return None
            return float(setpoint) if isinstance(setpoint, int | float) else None
    return None


def _cmd_constants(args: argparse.Namespace, well: Well) -> None:
    write_json(run_constants(well), None)


def _tuning(args: argparse.Namespace) -> dict[str, Any]:
    tuning: dict[str, Any] = {}
    for text in args.tune:
        keys, value = parse_override(text)
        if len(keys) != 1:
            raise ValueError(f"--tune {text!r}: expected KEY=VALUE")
        tuning[keys[0]] = value
    for name in ("k0", "k1"):
        if getattr(args, name, None) is not None:
            tuning[name] = getattr(args, name)
    return tuning


def _case(args: argparse.Namespace, omega0: float) -> Case:
    from controller.config import SafetySettings
    from hil.studies.simulate import Case

    units = UNITS[getattr(args, "units", "si")]
    case = Case(
        omega0=units.si("speed", omega0),
        duration=args.duration,
        controller=args.controller,
        setpoint=None if args.setpoint is None else units.si("speed", args.setpoint),
        tuning=_tuning(args),
        derivative=getattr(args, "derivative", "centered"),
        disturbance=args.disturbance,
        seed=getattr(args, "seed", 0),
        max_step=getattr(args, "max_step", 1e-3),
        safety=None if args.ideal_actuator else SafetySettings(),
        engine=args.engine,
        rate_hz=args.rate_hz,
    )
    if case.controller != OPEN_LOOP:
        case.law_settings(1.0)  # the tuning is checked now, with the law's own message
    return case


def _cmd_simulate(args: argparse.Namespace, well: Well) -> None:
    if args.scenario is not None:
        _simulate_scenario(args)
        return
    if args.omega0 is None:
        raise ValueError("simulate: --omega0 or --scenario is required")
    case = _case(args, args.omega0)
    run_simulate(well, case, args.window, args.csv, args.summary, args.plot, args.units)


def _simulate_scenario(args: argparse.Namespace) -> None:
    from hil.harness.scenario import load_scenario
    from hil.harness.virtual_loop import run_virtual

    scenario = load_scenario(args.scenario)
    transport = scenario.plant.get("mwd", {}).get("transport", "can")
    run = run_virtual(scenario, transport)
    summary = {**run.summary, "scenario": scenario.name, "transport": transport}
    summary["controller"] = run.controller.stats()
    summary["plant"] = run.plant.stats()
    if args.csv is not None:
        from hil.studies.simulate import signals_from_records

        write_csv(signals_from_records(run.records), args.csv)
    write_json(summary, args.summary)


def _cmd_sweep(args: argparse.Namespace, well: Well) -> None:
    if args.count < 1:
        raise ValueError(f"--count must be >= 1, got {args.count}")
    base = _case(args, args.omega0_from)
    from hil.studies.sweep import case_grid, sweep

    values = np.linspace(args.omega0_from, args.omega0_to, args.count)
    write_json(sweep(well, case_grid(base, values)), args.out)


def _cmd_certify(args: argparse.Namespace, well: Well) -> int:
    report = _run_synthesis_command(args, well)
    write_json(report, None)
    failed = str(report.get("verdict", "")).startswith("not a certificate")
    return EXIT_CHECK_FAILED if args.command == "verify" and failed else 0


def _cmd_hil(args: argparse.Namespace, well: Well) -> None:
    result = _run_hil_command(args)
    if result is not None:
        write_json(result, None)


def _cmd_review(args: argparse.Namespace, well: Well) -> None:
    _run_review(args)


def _cmd_demo(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.demo import run_demo

    write_json(run_demo(well, args.out, args.well), None)


def _listed(values: Sequence[str]) -> list[str]:
    """``a b`` or ``a,b``: the items of a list flag."""
    return [item for value in values for item in value.split(",") if item]


def _cmd_compare(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.compare import print_progress, run_compare
    from hil.studies.compare_report import write_report

    setpoints = []
    for text in _listed(args.setpoints):
        try:
            setpoints.append(finite_float(text))
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"--setpoints: {exc}") from None
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    rows, traces = run_compare(
        well,
        _listed(args.controllers),
        setpoints,
        _listed(args.cases),
        workers=args.workers or None,
        progress=print_progress,
        engine=args.engine,
    )
    header = (
        f"Well: {args.well or 'the paper table'}; engine {args.engine}; engagement at "
        f"{ENGAGEMENT_SPEED:g} rad/s, {DURATION_S:g} s runs, metrics over the last half. "
        "Reproduce: `stickslip compare` with the same flags."
    )
    write_json(write_report(rows, traces, args.out, header), None)


def _cmd_figures(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.figures import write_paper_figures

    write_json(write_paper_figures(well, args.out, args.duration), None)


def _study_tuning(args: argparse.Namespace) -> dict[str, Any]:
    tuning = _tuning(args)
    if tuning and args.controller == OPEN_LOOP:
        raise ValueError("--tune: the open loop 'none' has no tuning")
    if tuning:
        from controller.config import SafetySettings
        from hil.studies.simulate import Case

        Case(omega0=10.0, controller=args.controller, tuning=tuning).law_settings(1.0).build(
            SafetySettings(), load_well(getattr(args, "well", None))
        )
    return tuning


def _check_workers(args: argparse.Namespace) -> int | None:
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    return args.workers or None


def _cmd_map(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.stick_slip_map import MapSpec
    from hil.studies.study_commands import map_axes, run_map_command

    units = UNITS[args.units]
    spec = MapSpec(
        controller=args.controller,
        axes=map_axes(well, args.omega0, args.wob, args.param, units),
        duration_s=args.duration,
        tuning=_study_tuning(args),
        seed=args.seed,
    )
    well_path = str(args.well or "the paper's table")
    write_json(
        run_map_command(
            well, well_path, spec, args.out, units, _check_workers(args), args.scheduler
        ),
        None,
    )


def _cmd_montecarlo(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.montecarlo import DEFAULT_UNCERTAINTY, MonteCarloSpec, parse_uncertainty
    from hil.studies.study_commands import run_montecarlo_command

    units = UNITS[args.units]
    uncertainty = dict(parse_uncertainty(text) for text in args.uncertainty)
    spec = MonteCarloSpec(
        controller=args.controller,
        omega0=units.si("speed", args.omega0),
        setpoint=None if args.setpoint is None else units.si("speed", args.setpoint),
        samples=args.samples,
        uncertainty=uncertainty or dict(DEFAULT_UNCERTAINTY),
        duration_s=args.duration,
        seed=args.seed,
        tuning=_study_tuning(args),
    )
    well_path = str(args.well or "the paper's table")
    write_json(
        run_montecarlo_command(
            well, well_path, spec, args.out, _check_workers(args), args.scheduler
        ),
        None,
    )


COMMANDS: dict[str, Callable[[argparse.Namespace, Well], int | None]] = {
    "constants": _cmd_constants,
    "simulate": _cmd_simulate,
    "sweep": _cmd_sweep,
    "verify": _cmd_certify,
    "synthesize": _cmd_certify,
    "envelope": _cmd_certify,
    "analyze": _cmd_certify,
    "hil": _cmd_hil,
    "review": _cmd_review,
    "demo": _cmd_demo,
    "figures": _cmd_figures,
    "compare": _cmd_compare,
    "map": _cmd_map,
    "montecarlo": _cmd_montecarlo,
}
