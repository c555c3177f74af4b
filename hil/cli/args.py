"""The flags the commands share, their types and the exit statuses of ``stickslip``."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil.engines.names import CONTROLLER_CHOICES, ENGINES
from hil.units import UNITS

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
    from rigkit.settings import unwritable

    path = Path(text)
    reason = unwritable(path)
    if reason is not None:
        raise argparse.ArgumentTypeError(f"{text}: {reason}")
    return path


def add_well(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--well", type=Path, default=None, help="well TOML (default: the paper's table)"
    )


def add_units(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--units",
        choices=tuple(UNITS),
        default="si",
        help="units of speed/torque/force flags and plots: si (rad/s, N m, N) or field "
        "(rpm, ft lbf, klbf); JSON stays SI",
    )


def add_law(
    parser: argparse.ArgumentParser,
    default: str,
    engine: str,
    setpoint_default: str = "--omega0",
    field_units: bool = True,
) -> None:
    parser.add_argument(
        "--controller",
        choices=CONTROLLER_CHOICES,
        metavar="LAW",
        default=default,
        help=f"'none' (open loop) or a registered law: %(choices)s (default: {default})",
    )
    parser.add_argument(
        "--setpoint",
        type=finite_float,
        default=None,
        help=f"requested bit speed [{'rad/s; rpm with --units field' if field_units else 'rad/s'}]"
        f" (default: {setpoint_default})",
    )
    parser.add_argument("--k0", type=finite_float, default=None, help="gain K0 of (26)")
    parser.add_argument("--k1", type=finite_float, default=None, help="gain K1 of (26)")
    parser.add_argument(
        "--tune",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one key of the law's tuning, as in its [law.NAME] table (repeatable)",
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


def add_study_flags(parser: argparse.ArgumentParser) -> None:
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
    add_units(parser)
    parser.add_argument("--out", type=Path, required=True, help="study directory")
    add_well(parser)


def add_certificate_run(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("certificate", type=Path, help="a certificate JSON of synthesize")
    parser.add_argument(
        "--omega0", type=finite_float, default=40.0, help="engagement speed Omega0 [rad/s]"
    )


def listed(values: Sequence[str]) -> list[str]:
    """``a b`` or ``a,b``: the items of a list flag."""
    return [item for value in values for item in value.split(",") if item]


def tuning_flags(args: argparse.Namespace) -> dict[str, Any]:
    """The law's tuning from ``--tune KEY=VALUE`` (and ``--k0``, ``--k1``)."""
    from rigkit.settings import parse_override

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


def workers_flag(args: argparse.Namespace) -> int | None:
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    return args.workers or None
