"""``stickslip``: the product's tool: demo, HIL runs and review, offline studies (simulate,
compare, map, montecarlo), certificates of Theorem 2 and the paper's figures.

This module builds the parser and dispatches; the commands live in :mod:`hil.commands`,
imported once the flags parse, so that every command starts quickly.  Errors in the
user's input (a bad well file, a NaN flag) end with a one-line message and exit 2.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from controller.settings import unwritable
from hil.studies.names import CASE_NAMES, CONTROLLERS, ENGINES, SETPOINTS, controller_names
from hil.units import UNITS

DESCRIPTION = (
    "Stick-slip suppression for drillstrings (Saldivar, Mondie, Loiseau, Rasvan): the "
    "closed-loop HIL demo, HIL runs and their review, offline studies (simulate, compare, "
    "map, montecarlo), certificates of Theorem 2 and the paper's figures.  SI units inside "
    "and in every JSON file; --units field reads and plots rpm, ft lbf and klbf where offered."
)
EXIT_USAGE = 2
EXIT_CHECK_FAILED = 1
EXIT_INTERRUPTED = 130


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Every flag's help ends with its default, unless the help names it already or there
    is none to show."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        shown = not (
            default is None or default is False or default == [] or default == "==SUPPRESS=="
        )
        if action.option_strings and shown and "default" not in text:
            text += " (default: %(default)s)"
        return text


class HelpfulParser(argparse.ArgumentParser):
    def __init__(self, *args: Any, **kwargs: Any):
        kwargs.setdefault("formatter_class", DefaultsHelpFormatter)
        super().__init__(*args, **kwargs)


class VersionAction(argparse.Action):
    """``--version``: the installed package's version, looked up only when asked."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        from controller.version import product_version

        print(f"{parser.prog} {product_version()}")
        parser.exit()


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
        help="requested bit speed [rad/s; rpm with --units field] (default: --omega0)",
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


def _add_certificate_run(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("certificate", type=Path, help="a certificate JSON of synthesize")
    parser.add_argument(
        "--omega0", type=finite_float, default=40.0, help="engagement speed Omega0 [rad/s]"
    )


def _add_units(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--units",
        choices=tuple(UNITS),
        default="si",
        help="units of speed/torque/force flags and plots: si (rad/s, N m, N) or field "
        "(rpm, ft lbf, klbf); JSON stays SI",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = HelpfulParser(prog="stickslip", description=DESCRIPTION)
    parser.add_argument("--version", action=VersionAction, help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=HelpfulParser)

    p = sub.add_parser("constants", help="derived constants of (3) and (7) as JSON")
    _add_well(p)

    p = sub.add_parser("simulate", help="in-process run in virtual time")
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
    _add_law(p, default="none", engine="runtime")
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
    _add_units(p)
    _add_well(p)

    p = sub.add_parser("sweep", help="batch of in-process runs over a range of setpoints")
    p.add_argument(
        "--omega0-from", type=finite_float, required=True, help="first engagement speed [rad/s]"
    )
    p.add_argument(
        "--omega0-to", type=finite_float, required=True, help="last engagement speed [rad/s]"
    )
    p.add_argument("--count", type=int, default=12, help="number of engagement speeds")
    _add_law(p, default="paper", engine="compiled")
    p.add_argument("--duration", type=finite_float, default=60.0, help="simulated seconds")
    p.add_argument(
        "--disturbance", type=finite_float, default=0.0, help="bound W on |omega| [rad/s^2]"
    )
    p.add_argument("--out", type=output_file, default=None, help="JSON file (default: stdout)")
    _add_well(p)

    p = sub.add_parser("verify", help="check a certificate of Theorem 2 in float64")
    p.add_argument("certificate", type=Path)
    p.add_argument("--mu", type=finite_float, default=None, help="evaluate t*(mu, phi) of (14)")
    p.add_argument(
        "--phi-norm", type=finite_float, default=None, help="norm of the initial function in (14)"
    )
    _add_well(p)

    p = sub.add_parser("synthesize", help="design gains and a certificate (cvxpy, Clarabel)")
    p.add_argument(
        "--sigma", type=finite_float, required=True, help="decay rate sigma > 0 of Theorem 2"
    )
    p.add_argument(
        "--omega-bound",
        type=finite_float,
        default=0.8,
        help="bound on the disturbance omega of (3) [rad/s^2]",
    )
    p.add_argument(
        "--objective",
        choices=("bound", "sigma"),
        default="bound",
        help="minimise the bound (13) or maximise sigma",
    )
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
    p.add_argument("--out", type=output_file, required=True, help="certificate JSON")
    _add_well(p)

    p = sub.add_parser("envelope", help="check the certified envelope (13) in simulation")
    _add_certificate_run(p)
    p.add_argument("--trials", type=int, default=20, help="disturbed runs")
    p.add_argument("--duration", type=finite_float, default=12.0, help="seconds per run")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run's disturbance")
    _add_well(p)

    p = sub.add_parser("analyze", help="spectrum of the linearised closed loop")
    _add_certificate_run(p)
    p.add_argument("--derivative-filter", type=finite_float, default=0.05, help="T_f [s]")
    _add_well(p)

    p = sub.add_parser("hil", help="hardware-in-the-loop runs with real processes")
    hil_sub = p.add_subparsers(dest="hil_command", required=True, parser_class=HelpfulParser)
    q = hil_sub.add_parser("run", help="run one scenario: CAN server, plant and controller")
    q.add_argument("--scenario", default="demo", help="built-in name or TOML file")
    q.add_argument(
        "--mode",
        choices=("lockstep", "realtime"),
        default=None,
        help="override the scenario's [loop] mode",
    )
    q.add_argument(
        "--transport",
        choices=("can", "zenoh"),
        default="can",
        help="the MWD link: virtual CAN or Zenoh",
    )
    q.add_argument("--duration", type=finite_float, default=None, help="override [s]")
    q.add_argument("--out", type=Path, default=Path("runs/hil"), help="run directory")
    q.add_argument(
        "--hmi",
        action="store_true",
        help="serve the driller's interfaces on loopback: OPC UA on port 4840, the web HMI on "
        "http://127.0.0.1:8580/ (user driller, a password printed at start)",
    )
    q.add_argument("--hmi-users", type=Path, default=None, help="the HMI's users file (with --hmi)")
    q = hil_sub.add_parser("scenarios", help="list the built-in scenarios, a line each")
    q.add_argument("--json", action="store_true", help="print JSON instead of text")

    p = sub.add_parser("review", help="metrics, events and timing of a run, from its .rrd files")
    p.add_argument(
        "targets", type=Path, nargs="+", help="run directory or .rrd files (e.g. rotated ones)"
    )
    p.add_argument("--plot", type=output_file, default=None, help="PNG dashboard")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    _add_units(p)

    p = sub.add_parser(
        "demo", help="the main job: a closed-loop HIL demo (default: the paper's well)"
    )
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="run directory")
    _add_well(p)

    p = sub.add_parser(
        "compare",
        help="head-to-head: our laws against the rigs' soft-torque baselines",
        description="Every controller at every requested bit speed and case, from engagement "
        "at 10 rad/s for 60 s, metrics over the last 30 s: compare.json, compare.md, plots.",
    )
    p.add_argument(
        "--controllers", nargs="+", default=list(CONTROLLERS), metavar="LAW", help="laws to run"
    )
    p.add_argument(
        "--setpoints",
        nargs="+",
        default=[f"{z:g}" for z in SETPOINTS],
        metavar="RAD_S",
        help="requested bit speeds [rad/s]",
    )
    p.add_argument(
        "--cases",
        nargs="+",
        default=["nominal", "inertia"],
        metavar="CASE",
        help=f"any of {', '.join(CASE_NAMES)} (default: nominal inertia)",
    )
    p.add_argument("--engine", choices=ENGINES, default="compiled", help="see simulate --engine")
    p.add_argument("--workers", type=int, default=0, help="processes (default: one per core)")
    p.add_argument("--out", type=Path, required=True, help="report directory")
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
    p.add_argument("--out", type=Path, required=True, help="figures directory")
    p.add_argument(
        "--duration", type=finite_float, default=40.0, help="simulated seconds per figure"
    )
    _add_well(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Exit status: 0 done, 1 a check that failed (``verify`` on a non-certificate), 2 bad
    input, 130 interrupted (Ctrl-C; no traceback).  A closed pipe (``| head``) ends quietly."""
    # a command's start allocates some million long-lived objects (numba's, above all):
    # collected at Python's default rate they cost a quarter of a second of traversals
    gc.set_threshold(100_000, 50, 100)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        from controller.well import load_well
        from hil.commands import COMMANDS

        well = load_well(getattr(args, "well", None))
        return COMMANDS[args.command](args, well) or 0
    except BrokenPipeError:
        # the reader went away: say nothing more, and let the interpreter not try to flush
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("stickslip: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (ValueError, RuntimeError, OSError) as exc:  # a WellError is a ValueError
        print(f"stickslip: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
