"""``stickslip writer-key FILE``: a new secret key a controller signs its commands with."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "file",
        type=Path,
        help="the key file to make (mode 0600; an existing file is never replaced)",
    )


def run(args: argparse.Namespace, well: Well) -> None:
    from rigkit.command_auth import read_key_file, write_key_file

    try:
        write_key_file(args.file)
    except FileExistsError:
        raise ValueError(f"{args.file}: exists; a key is never replaced in place") from None
    read_key_file(args.file, str(args.file))  # as the services will read it
    print(
        f"wrote {args.file}: name it in the controller's [command] key_file and in the "
        "plant's [gateway] writer_keys"
    )


COMMAND = Command(
    "writer-key",
    "make a controller's command-signing key (for [command] key_file and [gateway] writer_keys)",
    arguments,
    run,
)
