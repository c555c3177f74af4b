"""``stickslip``: the tool CLI (constants, simulate, figures).

Each subcommand parses its flags, then calls a typed function; errors in the user's
input (a bad well file, a NaN flag) end with a one-line message and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controller.config import SafetySettings
from controller.process.entry import product_version
from controller.settings import parse_override, unwritable
from controller.well import Well, WellError, load_well
from hil.studies.compare import CASES, CONTROLLERS, DURATION_S, ENGAGEMENT_SPEED, SETPOINTS
from hil.studies.metrics import run_metrics
from hil.studies.simulate import (
    ENGINES,
    OPEN_LOOP,
    TRACE_COLUMNS,
    Case,
    Signals,
    controller_names,
    signals_from_records,
    simulate,
)
from hil.studies.sweep import case_grid, sweep
from hil.units import UNITS

EXIT_USAGE = 2
EXIT_CHECK_FAILED = 1
EXIT_INTERRUPTED = 130


def finite_float(text: str) -> float:
    """argparse type: a finite float (NaN and inf are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def output_file(text: str) -> Path:
    """A file to write: its folder must exist and be writable (nothing is created for a
    mistyped path; the error comes before the run)."""
    path = Path(text)
    reason = unwritable(path)
    if reason is not None:
        raise argparse.ArgumentTypeError(f"{text}: {reason}")
    return path


def write_json(data: Any, path: Path | None) -> None:
    text = json.dumps(data, indent=2, allow_nan=False)
    if path is None:
        print(text)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def write_csv(trace: Signals, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = trace.columns()
    table = np.column_stack([columns[name] for name in TRACE_COLUMNS])
    np.savetxt(path, table, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.9g")


def run_constants(well: Well) -> dict[str, float]:
    return well.constants().as_dict()


def run_simulate(
    well: Well,
    scenario: Case,
    window: float | None,
    csv_path: Path | None,
    summary_path: Path | None,
    plot_path: Path | None,
) -> dict[str, Any]:
    trace = simulate(well, scenario)
    summary = run_metrics(
        trace.t,
        trace.bit_speed,
        trace.axial_y,
        trace.surface_torque,
        scenario.requested,
        window,
    )
    summary["omega0"] = scenario.omega0
    summary["controller"] = scenario.controller
    summary["setpoint"] = scenario.requested
    if scenario.controller != OPEN_LOOP:
        summary["engine"] = scenario.engine
    if csv_path is not None:
        write_csv(trace, csv_path)
    if plot_path is not None:
        from hil.studies.plots import plot_trace

        plot_trace(
            trace,
            plot_path,
            f"Omega0 = {scenario.omega0:g} rad/s, controller {scenario.controller}",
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
    from hil.harness.scenario import load_scenario, scenario_catalogue

    if args.hil_command == "scenarios":
        catalogue = scenario_catalogue()
        if args.json:
            return [{"name": name, "description": text} for name, text in catalogue]
        width = max(len(name) for name, _ in catalogue)
        print("\n".join(f"{name:<{width}}  {text}" for name, text in catalogue))
        return None
    from hil.harness.session import run_hil

    scenario = load_scenario(args.scenario)
    return run_hil(scenario, args.transport, args.out, args.mode, args.duration, progress=True)


def _run_review(args: argparse.Namespace) -> None:
    from hil.review.report import format_text, plot_dashboard, review

    report, contents = review(*args.targets)
    if args.plot is not None:
        plot_dashboard(contents, args.plot, f"stickslip run {', '.join(report['recording_ids'])}")
        report["plot"] = str(args.plot)
    if args.json:
        write_json(report, None)
    else:
        print(format_text(report))


def _add_well(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--well", type=Path, default=None, help="well TOML (default: the paper's table)"
    )


def _add_law(parser: argparse.ArgumentParser, default: str, engine: str) -> None:
    names = controller_names()
    parser.add_argument(
        "--controller",
        choices=names,
        default=default,
        help=f"'none' (open loop) or a registered law (default: {default})",
    )
    parser.add_argument(
        "--setpoint",
        type=finite_float,
        default=None,
        help="requested bit speed [rad/s] (default: --omega0, the paper's Omega0)",
    )
    parser.add_argument("--k0", type=finite_float, default=None, help="gain K0 of (26)")
    parser.add_argument("--k1", type=finite_float, default=None, help="gain K1 of (26)")
    parser.add_argument(
        "--tune",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one key of the law's tuning, as in the [law] table (repeatable)",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default=engine,
        help="runtime: the controller's own runtime in lockstep with the plant (the offline "
        "twin of a HIL run); compiled: the law inside the compiled plant loop, for speed "
        f"(default: {engine})",
    )
    parser.add_argument(
        "--rate-hz",
        type=finite_float,
        default=None,
        help="control rate [Hz] (default: 200 for the runtime engine, every plant step for "
        "the compiled one)",
    )
    parser.add_argument(
        "--ideal-actuator",
        action="store_true",
        help="no command limiter (the paper's velocity source); default: the product's limits",
    )


def _add_study_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--tune", action="append", default=[], metavar="KEY=VALUE", help="law tuning key"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the study's draws")
    parser.add_argument(
        "--workers", type=int, default=0, help="local processes (default: one per core)"
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on this Dask distributed scheduler (e.g. tcp://127.0.0.1:8786) instead",
    )
    _add_units(parser)
    parser.add_argument("--out", type=Path, required=True, help="study directory")
    _add_well(parser)


def _add_units(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--units",
        choices=tuple(UNITS),
        default="si",
        help="units of speed/torque/force flags and plots: si (rad/s, N m, N) or field "
        "(rpm, ft lbf, klbf); JSON stays SI",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stickslip", description=__doc__)
    parser.add_argument("--version", action="version", version=f"%(prog)s {product_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("constants", help="derived constants of (3) and (7) as JSON")
    _add_well(p)

    p = sub.add_parser("simulate", help="in-process run in virtual time")
    p.add_argument(
        "--omega0", type=finite_float, default=None, help="top-drive speed at engagement [rad/s]"
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="NAME_OR_FILE",
        help="run a HIL scenario in-process instead (virtual time, the controller's runtime, "
        "the scenario's [mwd] link and profile): the offline twin of `hil run`",
    )
    _add_law(p, default="none", engine="runtime")
    p.add_argument("--duration", type=finite_float, default=30.0, help="simulated seconds")
    p.add_argument("--disturbance", type=finite_float, default=0.0, help="bound W on |omega|")
    p.add_argument("--seed", type=int, default=0, help="seed of the disturbance")
    p.add_argument("--derivative", choices=("centered", "backward", "exact"), default="centered")
    p.add_argument("--max-step", type=finite_float, default=1e-3, help="largest plant step [s]")
    p.add_argument("--window", type=finite_float, default=None, help="metrics window [s]")
    p.add_argument("--csv", type=output_file, default=None)
    p.add_argument(
        "--summary", type=output_file, default=None, help="summary JSON (default: stdout)"
    )
    p.add_argument("--plot", type=output_file, default=None)
    _add_well(p)

    p = sub.add_parser("sweep", help="batch of in-process runs over a range of setpoints")
    p.add_argument("--omega0-from", type=finite_float, required=True)
    p.add_argument("--omega0-to", type=finite_float, required=True)
    p.add_argument("--count", type=int, default=12, help="number of engagement speeds")
    _add_law(p, default="paper", engine="compiled")
    p.add_argument("--duration", type=finite_float, default=60.0)
    p.add_argument("--disturbance", type=finite_float, default=0.0)
    p.add_argument("--out", type=output_file, default=None, help="JSON file (default: stdout)")
    _add_well(p)

    p = sub.add_parser("verify", help="check a certificate of Theorem 2 in float64")
    p.add_argument("certificate", type=Path)
    p.add_argument("--mu", type=finite_float, default=None, help="evaluate t*(mu, phi) of (14)")
    p.add_argument("--phi-norm", type=finite_float, default=None)
    _add_well(p)

    p = sub.add_parser("synthesize", help="design gains and a certificate (cvxpy, Clarabel)")
    p.add_argument("--sigma", type=finite_float, required=True)
    p.add_argument("--omega-bound", type=finite_float, default=0.8)
    p.add_argument("--objective", choices=("bound", "sigma"), default="bound")
    p.add_argument(
        "--strongly-stable",
        action="store_true",
        help="keep |d| + |b K0| < 1: robust to delay mismatch (objective bound)",
    )
    p.add_argument(
        "--gains",
        type=finite_float,
        nargs=2,
        metavar=("K0", "K1"),
        default=None,
        help="certify these gains instead of searching",
    )
    p.add_argument("--out", type=output_file, required=True)
    _add_well(p)

    p = sub.add_parser("envelope", help="check the certified envelope (13) in simulation")
    p.add_argument("certificate", type=Path)
    p.add_argument("--omega0", type=finite_float, default=40.0)
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--duration", type=finite_float, default=12.0)
    p.add_argument("--seed", type=int, default=0)
    _add_well(p)

    p = sub.add_parser("analyze", help="spectrum of the linearised closed loop")
    p.add_argument("certificate", type=Path)
    p.add_argument("--omega0", type=finite_float, default=40.0)
    p.add_argument("--derivative-filter", type=finite_float, default=0.05, help="T_f [s]")
    _add_well(p)

    p = sub.add_parser("hil", help="hardware-in-the-loop runs with real processes")
    hil_sub = p.add_subparsers(dest="hil_command", required=True)
    q = hil_sub.add_parser("run", help="run one scenario: CAN server, plant and controller")
    q.add_argument("--scenario", default="demo", help="built-in name or TOML file")
    q.add_argument("--mode", choices=("lockstep", "realtime"), default=None)
    q.add_argument("--transport", choices=("can", "zenoh"), default="can")
    q.add_argument("--duration", type=finite_float, default=None, help="override [s]")
    q.add_argument("--out", type=Path, default=Path("runs/hil"))
    q = hil_sub.add_parser("scenarios", help="list the built-in scenarios, a line each")
    q.add_argument("--json", action="store_true", help="print JSON instead of text")

    p = sub.add_parser("review", help="metrics, events and timing of a run, from its .rrd files")
    p.add_argument(
        "targets", type=Path, nargs="+", help="run directory or .rrd files (e.g. rotated ones)"
    )
    p.add_argument("--plot", type=output_file, default=None, help="PNG dashboard")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")

    p = sub.add_parser(
        "demo", help="the main job: a closed-loop HIL demo (default: the paper's well)"
    )
    p.add_argument("--out", type=Path, default=Path("runs/demo"))
    _add_well(p)

    p = sub.add_parser(
        "compare",
        help="head-to-head: our laws against the rigs' soft-torque baselines",
        description="Every controller at every requested bit speed and case, from engagement "
        "at 10 rad/s for 60 s, metrics over the last 30 s: compare.json, compare.md, plots.",
    )
    p.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), metavar="LAW")
    p.add_argument("--setpoints", nargs="+", default=[f"{z:g}" for z in SETPOINTS], metavar="RAD_S")
    p.add_argument(
        "--cases",
        nargs="+",
        default=["nominal", "inertia"],
        metavar="CASE",
        help=f"any of {', '.join(CASES)} (default: nominal inertia)",
    )
    p.add_argument("--engine", choices=ENGINES, default="compiled")
    p.add_argument("--workers", type=int, default=0, help="processes (default: one per core)")
    p.add_argument("--out", type=Path, required=True)
    _add_well(p)

    p = sub.add_parser(
        "map",
        help="stick-slip map: a grid of runs over surface speed x WOB (x any parameter)",
        description="Each cell engages at omega0 and requests omega0 at the bit, on the well "
        "with the cell's WOB and parameters (the law tuned on the given well); metrics over the "
        "last half: map.json, map.parquet and heat maps.  Resumable: run again into the same "
        "--out to finish a study.",
    )
    p.add_argument(
        "--controller", choices=controller_names(), default="product", help="law or 'none'"
    )
    p.add_argument(
        "--omega0",
        default=None,
        metavar="A:B:N",
        help="surface speed axis, in the --units speed unit (default: 2:20:40 rad/s)",
    )
    p.add_argument(
        "--wob",
        default=None,
        metavar="A:B:N",
        help="weight-on-bit axis, in the --units force unit (default: 0.5-1.5 x the well's, 40)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=A:B:N",
        help="one more axis: a well field (SI, e.g. length_m) or disturbance (repeatable)",
    )
    p.add_argument("--duration", type=finite_float, default=30.0, help="seconds per cell")
    _add_study_flags(p)

    p = sub.add_parser(
        "montecarlo",
        help="probability of stick-slip under parameter uncertainty",
        description="Samples draw each uncertain well parameter uniformly within +-its bound "
        "(default: mu_static, mu_coulomb and weight_on_bit_n +-20 %%); each runs like a map "
        "cell.  montecarlo.json: the probability with a 95 %% Wilson interval, and every sample.",
    )
    p.add_argument(
        "--controller", choices=controller_names(), default="product", help="law or 'none'"
    )
    p.add_argument(
        "--omega0", type=finite_float, default=10.0, help="engagement speed (--units speed unit)"
    )
    p.add_argument(
        "--setpoint",
        type=finite_float,
        default=None,
        help="requested bit speed (--units speed unit; default: --omega0)",
    )
    p.add_argument("--samples", type=int, default=200, help="number of samples")
    p.add_argument(
        "--uncertainty",
        action="append",
        default=[],
        metavar="KEY=REL",
        help="relative bound of one well field, e.g. mu_static=0.2 or mu_static=20%% "
        "(repeatable; default: mu_static, mu_coulomb, weight_on_bit_n at 20 %%)",
    )
    p.add_argument("--duration", type=finite_float, default=30.0, help="seconds per sample")
    _add_study_flags(p)

    p = sub.add_parser("figures", help="the paper's figures 2-7 and their metrics")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--duration", type=finite_float, default=40.0)
    _add_well(p)
    return parser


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
    case = Case(
        omega0=omega0,
        duration=args.duration,
        controller=args.controller,
        setpoint=args.setpoint,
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
    run_simulate(well, case, args.window, args.csv, args.summary, args.plot)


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
        write_csv(signals_from_records(run.records), args.csv)
    write_json(summary, args.summary)


def _cmd_sweep(args: argparse.Namespace, well: Well) -> None:
    if args.count < 1:
        raise ValueError(f"--count must be >= 1, got {args.count}")
    base = _case(args, args.omega0_from)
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


def main(argv: Sequence[str] | None = None) -> int:
    """Exit status: 0 done, 1 a check that failed (``verify`` on a non-certificate), 2 bad
    input, 130 interrupted (Ctrl-C; no traceback).  A closed pipe (``| head``) ends quietly."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        well = load_well(getattr(args, "well", None))
        return COMMANDS[args.command](args, well) or 0
    except BrokenPipeError:
        # the reader went away: say nothing more, and let the interpreter not try to flush
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("stickslip: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (WellError, ValueError, RuntimeError, OSError) as exc:
        print(f"stickslip: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
