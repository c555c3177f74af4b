"""``stickslip demo``: the main job, a closed-loop HIL run with its figures."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.args import add_well
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("runs/demo"), help="run directory")
    add_well(p)


def run(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.demo import run_demo

    write_json(run_demo(well, args.out, args.well), None)


COMMAND = Command(
    "demo", "the main job: a closed-loop HIL demo (default: the paper's well)", arguments, run
)
