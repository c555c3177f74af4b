"""``stickslip repair FILE.rrd ...``: traces a crash left torn, made to verify again."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", type=Path, nargs="+", help=".rrd files (a killed service's)")


def run(args: argparse.Namespace, well: Well) -> None:
    from hil.review.repair import RepairError, repair

    for path in args.files:
        try:
            done = repair(path)
        except RepairError as exc:
            raise ValueError(str(exc)) from None
        if done["status"] == "whole":
            print(f"{path}: verifies already, left as it is")
        else:
            tail = done["rows_from_tail"]
            print(
                f"{path}: repaired, {done['bytes_kept']} of {done['bytes_torn']} bytes kept "
                f"(every complete message)"
                + (f", {tail} rows added from its tail" if tail else "")
                + f"; the torn file is {done['torn_kept_as']}"
            )


COMMAND = Command(
    "repair",
    "make a trace a crash left torn verify again (rerun rrd verify), keeping the original",
    arguments,
    run,
)
