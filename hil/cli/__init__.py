"""``stickslip``: the product's tool: demo, HIL runs and review, offline studies (simulate,
compare, map, montecarlo), certificates of Theorem 2 and the paper's figures.

The parser is built from the registered commands (:mod:`hil.cli.commands`, one module
each); a command imports its heavy modules only when it runs, so that every command starts
quickly.  Errors in the user's input (a bad well file, a NaN flag) end with a one-line
message and exit 2.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
from collections.abc import Sequence
from typing import Any

from hil.cli.args import EXIT_INTERRUPTED, EXIT_USAGE, HelpfulParser
from hil.cli.commands import REGISTERED

DESCRIPTION = (
    "Stick-slip suppression for drillstrings (Saldivar, Mondie, Loiseau, Rasvan): the "
    "closed-loop HIL demo, HIL runs and their review, offline studies (simulate, compare, "
    "map, montecarlo), certificates of Theorem 2 and the paper's figures.  SI units inside "
    "and in every JSON file; --units field reads and plots rpm, ft lbf and klbf where offered."
)


class VersionAction(argparse.Action):
    """``--version``: the installed package's version, looked up only when asked."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any, **kwargs: Any) -> None:
        from rigkit.version import product_version

        print(f"{parser.prog} {product_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = HelpfulParser(prog="stickslip", description=DESCRIPTION)
    parser.add_argument("--version", action=VersionAction, help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=HelpfulParser)
    for command in REGISTERED:
        child = sub.add_parser(command.name, help=command.help, description=command.description)
        command.arguments(child)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Exit status: 0 done, 1 a check that failed (``verify`` on a certificate whose
    conditions do not hold), 2 bad input (a file that is not a certificate among it), 130
    interrupted (Ctrl-C; no traceback).  A closed pipe (``| head``) ends quietly."""
    # a command's start allocates some million long-lived objects (numba's, above all):
    # collected at Python's default rate they cost a quarter of a second of traversals
    gc.set_threshold(100_000, 50, 100)
    args = build_parser().parse_args(argv)
    commands = {command.name: command for command in REGISTERED}
    try:
        from rigkit.well import load_well

        well = load_well(getattr(args, "well", None))
        return commands[args.command].run(args, well) or 0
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
