"""``stickslip``: the tool CLI (constants, simulate, figures).

Each subcommand parses its flags, then calls a typed function; errors in the user's
input (a bad well file, a NaN flag) end with a one-line message and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from controller.law import DelayedFeedbackGains
from controller.well import Well, WellError, load_well
from hil.studies.metrics import summarize
from hil.studies.simulate import CONTROLLERS, TRACE_COLUMNS, Scenario, Trace, simulate
from hil.studies.sweep import scenario_grid, sweep

EXIT_USAGE = 2


def finite_float(text: str) -> float:
    """argparse type: a finite float (NaN and inf are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def write_json(data: Any, path: Path | None) -> None:
    text = json.dumps(data, indent=2, allow_nan=False)
    if path is None:
        print(text)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def write_csv(trace: Trace, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = trace.columns()
    table = np.column_stack([columns[name] for name in TRACE_COLUMNS])
    np.savetxt(path, table, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.9g")


def run_constants(well: Well) -> dict[str, float]:
    return well.constants().as_dict()


def run_simulate(
    well: Well,
    scenario: Scenario,
    window: float | None,
    csv_path: Path | None,
    summary_path: Path | None,
    plot_path: Path | None,
) -> dict[str, Any]:
    trace = simulate(well, scenario)
    summary: dict[str, Any] = dict(summarize(trace.t, trace.bit_speed, trace.axial_y, window))
    summary["omega0"] = scenario.omega0
    summary["controller"] = scenario.controller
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
    from hil.harness.scenario import builtin_scenarios, load_scenario

    if args.hil_command == "scenarios":
        return builtin_scenarios()
    from hil.harness.session import run_hil

    return run_hil(load_scenario(args.scenario), args.transport, args.out, args.mode, args.duration)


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="stickslip", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("constants", help="derived constants of (3) and (7) as JSON")
    _add_well(p)

    p = sub.add_parser("simulate", help="in-process run in virtual time")
    p.add_argument("--omega0", type=finite_float, required=True, help="setpoint Omega0 [rad/s]")
    p.add_argument("--controller", choices=CONTROLLERS, default="none")
    p.add_argument("--duration", type=finite_float, default=30.0, help="simulated seconds")
    p.add_argument("--disturbance", type=finite_float, default=0.0, help="bound W on |omega|")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--k0", type=finite_float, default=DelayedFeedbackGains().k0)
    p.add_argument("--k1", type=finite_float, default=DelayedFeedbackGains().k1)
    p.add_argument("--derivative", choices=("centered", "backward", "exact"), default="centered")
    p.add_argument("--max-step", type=finite_float, default=1e-3, help="largest plant step [s]")
    p.add_argument("--window", type=finite_float, default=None, help="metrics window [s]")
    p.add_argument("--csv", type=Path, default=None)
    p.add_argument("--summary", type=Path, default=None, help="summary JSON (default: stdout)")
    p.add_argument("--plot", type=Path, default=None)
    _add_well(p)

    p = sub.add_parser("sweep", help="batch of in-process runs over a range of setpoints")
    p.add_argument("--omega0-from", type=finite_float, required=True)
    p.add_argument("--omega0-to", type=finite_float, required=True)
    p.add_argument("--count", type=int, default=12)
    p.add_argument("--controller", choices=CONTROLLERS, default="paper")
    p.add_argument("--duration", type=finite_float, default=60.0)
    p.add_argument("--disturbance", type=finite_float, default=0.0)
    p.add_argument("--out", type=Path, default=None, help="JSON file (default: stdout)")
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
    p.add_argument("--out", type=Path, required=True)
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
    hil_sub.add_parser("scenarios", help="list the built-in scenarios")

    p = sub.add_parser("review", help="metrics, events and timing of a run, from its .rrd files")
    p.add_argument(
        "targets", type=Path, nargs="+", help="run directory or .rrd files (e.g. rotated ones)"
    )
    p.add_argument("--plot", type=Path, default=None, help="PNG dashboard")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")

    p = sub.add_parser("demo", help="the main job: a closed-loop demo on the default well")
    p.add_argument("--out", type=Path, default=Path("runs/demo"))
    _add_well(p)

    p = sub.add_parser("figures", help="the paper's figures 2-7 and their metrics")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--duration", type=finite_float, default=40.0)
    _add_well(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        well = load_well(getattr(args, "well", None))
        if args.command == "constants":
            write_json(run_constants(well), None)
        elif args.command == "simulate":
            scenario = Scenario(
                omega0=args.omega0,
                duration=args.duration,
                controller=args.controller,
                gains=DelayedFeedbackGains(args.k0, args.k1),
                derivative=args.derivative,
                disturbance=args.disturbance,
                seed=args.seed,
                max_step=args.max_step,
            )
            run_simulate(well, scenario, args.window, args.csv, args.summary, args.plot)
        elif args.command == "sweep":
            if args.count < 1:
                raise ValueError(f"--count must be >= 1, got {args.count}")
            base = Scenario(
                omega0=args.omega0_from,
                duration=args.duration,
                controller=args.controller,
                disturbance=args.disturbance,
            )
            values = np.linspace(args.omega0_from, args.omega0_to, args.count)
            write_json(sweep(well, scenario_grid(base, values)), args.out)
        elif args.command in ("verify", "synthesize", "envelope", "analyze"):
            write_json(_run_synthesis_command(args, well), None)
        elif args.command == "hil":
            write_json(_run_hil_command(args), None)
        elif args.command == "review":
            _run_review(args)
        elif args.command == "demo":
            from hil.studies.demo import run_demo

            write_json(run_demo(well, args.out), None)
        elif args.command == "figures":
            from hil.studies.figures import write_paper_figures

            table = write_paper_figures(well, args.out, args.duration)
            write_json(table, None)
    except (WellError, ValueError, RuntimeError, OSError) as exc:
        print(f"stickslip: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
