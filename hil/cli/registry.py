"""A command of ``stickslip``: its name, its flags and what it runs.

A command is one module of :mod:`hil.cli.commands` holding a :class:`Command` named
``COMMAND``, and one line in that package's ``REGISTERED``.  The module imports nothing
heavy at its top: its ``run`` imports what it needs, so that every command starts
quickly.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rigkit.well import Well


@dataclass(frozen=True)
class Command:
    """``name``, its one-line ``help``, ``arguments`` (adds the flags to its parser) and
    ``run`` (the parsed flags and the ``--well`` it was given, or the paper's; returns the
    exit status, None for 0)."""

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Well], int | None]
    description: str | None = None
