"""The shape both services' ``main`` share: parse, configure logging, load settings, run.

Exit status 0 after a clean stop, 2 for bad configuration (one line on stderr naming
the key).  SIGTERM and SIGINT stop the service's loop through a ``threading.Event``;
once the service has shut down they are ignored, so a stop that meets a service already
on its way out still ends in status 0.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from rigkit.process.notify import ignore_stop_signals, install_stop_handlers
from rigkit.settings import SettingsError, load_settings
from rigkit.settings.describe import config_schema, key_rows, walk
from rigkit.telemetry import TraceFileError
from rigkit.transport.channel import TransportConfigError
from rigkit.version import product_version

C = TypeVar("C")
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")
CONFIG_ERRORS: tuple[type[Exception], ...] = (SettingsError, TransportConfigError, TraceFileError)


def describe_config(config_type: type, prog: str, schema: bool = False) -> str:
    """The config's keys, a line each (``--keys``), or its JSON Schema (``--schema``)."""
    if schema:
        return json.dumps(config_schema(config_type, f"{prog} config"), indent=2)
    lines = []
    for section, cls in walk(config_type):
        for row in key_rows(cls, section):
            unit = f" [{row.unit}]" if row.unit else ""
            bound = f" {row.range}" if row.range else ""
            lines.append(
                f"{row.key} ({row.type}{unit}{bound}; default {row.default!r}): {row.help}"
            )
    return "\n".join(lines)


def service_main(
    prog: str,
    description: str | None,
    config_type: type[C],
    run: Callable[[C, threading.Event], Any],
    argv: Sequence[str] | None,
    config_errors: tuple[type[Exception], ...] = CONFIG_ERRORS,
) -> int:
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--version", action="version", version=f"%(prog)s {product_version()}")
    parser.add_argument("--config", type=Path, default=None, help="TOML file")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one setting (repeatable)",
    )
    parser.add_argument(
        "--log-level", default="INFO", type=str.upper, choices=LOG_LEVELS, help="default: INFO"
    )
    parser.add_argument(
        "--keys",
        action="store_true",
        help="print every config key with its type, default, unit, range and meaning, and exit",
    )
    parser.add_argument(
        "--schema", action="store_true", help="print the config file's JSON Schema and exit"
    )
    args = parser.parse_args(argv)
    if args.keys or args.schema:
        print(describe_config(config_type, prog, schema=args.schema))
        return 0
    logging.basicConfig(
        level=args.log_level.upper(),
        stream=sys.stderr,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    stop = threading.Event()
    try:
        config = load_settings(config_type, args.config, args.set)
        install_stop_handlers(stop)
        run(config, stop)
    except config_errors as exc:
        print(f"{prog}: config error: {exc}", file=sys.stderr)
        return 2
    finally:
        ignore_stop_signals()
    return 0
