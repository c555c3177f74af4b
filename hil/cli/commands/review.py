"""``stickslip review``: a run's metrics, events and timing, from its ``.rrd`` files alone."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.args import add_units, output_file
from hil.cli.output import write_json
from hil.cli.registry import Command
from hil.units import UNITS

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "targets", type=Path, nargs="+", help="run directory or .rrd files (e.g. rotated ones)"
    )
    p.add_argument("--plot", type=output_file, default=None, help="PNG dashboard")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    add_units(p)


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


def run(args: argparse.Namespace, well: Well) -> None:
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


COMMAND = Command(
    "review", "metrics, events and timing of a run, from its .rrd files", arguments, run
)
