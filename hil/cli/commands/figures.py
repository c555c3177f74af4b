"""``stickslip figures``: the paper's figures 2-7 and their metrics."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.args import add_well, finite_float
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, required=True, help="figures directory")
    p.add_argument(
        "--duration", type=finite_float, default=40.0, help="simulated seconds per figure"
    )
    add_well(p)


def run(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.figures import write_paper_figures

    write_json(write_paper_figures(well, args.out, args.duration), None)


COMMAND = Command("figures", "the paper's figures 2-7 and their metrics", arguments, run)
