"""``stickslip sweep``: a batch of offline runs over a range of engagement speeds."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.cli.args import add_law, add_well, finite_float, output_file
from hil.cli.commands.simulate import scenario_from_flags
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--omega0-from", type=finite_float, required=True, help="first engagement speed [rad/s]"
    )
    p.add_argument(
        "--omega0-to", type=finite_float, required=True, help="last engagement speed [rad/s]"
    )
    p.add_argument("--count", type=int, default=12, help="number of engagement speeds")
    add_law(
        p,
        default="paper",
        engine="compiled",
        setpoint_default="each run's omega0",
        field_units=False,
    )
    p.add_argument("--duration", type=finite_float, default=60.0, help="simulated seconds")
    p.add_argument(
        "--disturbance", type=finite_float, default=0.0, help="bound W on |omega| [rad/s^2]"
    )
    p.add_argument("--out", type=output_file, default=None, help="JSON file (default: stdout)")
    add_well(p)


def run(args: argparse.Namespace, well: Well) -> None:
    if args.count < 1:
        raise ValueError(f"--count must be >= 1, got {args.count}")
    base, options = scenario_from_flags(args, args.omega0_from, well)
    import numpy as np

    from hil.studies.sweep import engagement_grid, sweep

    values = np.linspace(args.omega0_from, args.omega0_to, args.count)
    write_json(sweep(engagement_grid(base, values), options), args.out)


COMMAND = Command("sweep", "batch of in-process runs over a range of setpoints", arguments, run)
