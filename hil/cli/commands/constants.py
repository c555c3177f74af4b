"""``stickslip constants``: the derived constants of (3) and (7) of a well, as JSON."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.cli.args import add_well
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(parser: argparse.ArgumentParser) -> None:
    add_well(parser)


def run(args: argparse.Namespace, well: Well) -> None:
    constants = well.constants()
    write_json({**constants.as_dict(), "units": dict(constants.UNITS)}, None)


COMMAND = Command("constants", "derived constants of (3) and (7) as JSON", arguments, run)
