"""``stickslip compare``: the head-to-head of our laws against the rigs' baselines."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.args import add_well, finite_float, listed
from hil.cli.output import write_json
from hil.cli.registry import Command
from hil.engines.names import ENGINES
from hil.studies.names import CASE_NAMES, CONTROLLERS, DURATION_S, ENGAGEMENT_SPEED, SETPOINTS

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controllers", nargs="+", default=list(CONTROLLERS), metavar="LAW", help="laws to run"
    )
    p.add_argument(
        "--setpoints",
        nargs="+",
        default=[f"{z:g}" for z in SETPOINTS],
        metavar="RAD_S",
        help="requested bit speeds [rad/s]",
    )
    p.add_argument(
        "--cases",
        nargs="+",
        default=list(CASE_NAMES),
        metavar="CASE",
        help=f"any of {', '.join(CASE_NAMES)} (default: all)",
    )
    p.add_argument(
        "--wired-pipe",
        nargs="*",
        default=["product"],
        metavar="LAW",
        help="laws that also run on a wired-pipe MWD, in rows of their own (default: product)",
    )
    p.add_argument(
        "--wob-assist",
        nargs="*",
        default=["product"],
        metavar="LAW",
        help="laws that also run with the WOB as a second input on the nominal and WOB "
        "cases, 120 s on the runtime engine, in rows of their own (default: product)",
    )
    p.add_argument("--engine", choices=ENGINES, default="compiled", help="see simulate --engine")
    p.add_argument("--workers", type=int, default=0, help="processes (default: one per core)")
    p.add_argument("--out", type=Path, required=True, help="report directory")
    add_well(p)


def run(args: argparse.Namespace, well: Well) -> None:
    from hil.studies.compare import print_progress, run_compare
    from hil.studies.compare_report import write_report

    setpoints = []
    for text in listed(args.setpoints):
        try:
            setpoints.append(finite_float(text))
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"--setpoints: {exc}") from None
    if args.workers < 0:
        raise ValueError(f"--workers must be >= 0, got {args.workers}")
    rows, traces = run_compare(
        well,
        listed(args.controllers),
        setpoints,
        listed(args.cases),
        workers=args.workers or None,
        progress=print_progress,
        engine=args.engine,
        wired_pipe=listed(args.wired_pipe),
        wob_assist=listed(args.wob_assist),
    )
    header = (
        f"Well: {args.well or 'the paper table'}; engine {args.engine}; engagement at "
        f"{ENGAGEMENT_SPEED:g} rad/s, {DURATION_S:g} s runs (wob_step 90 s), metrics over "
        "the last half.  Every law is told its own estimate of the well (each case says "
        "which: the nominal well unless the rig would know better) and reads the surface "
        "signals; the wired-pipe rows read a 200 Hz MWD link; the WOB-assist rows command the "
        "WOB too ([wob] command, the drawworks' hook load read), 120 s on the runtime engine.  "
        "Reproduce: `stickslip "
        "compare` with the same flags."
    )
    write_json(write_report(rows, traces, args.out, header), None)


COMMAND = Command(
    "compare",
    "head-to-head: our laws against the rigs' soft-torque baselines",
    arguments,
    run,
    description="Every controller at every requested bit speed and case, from engagement "
    "at 10 rad/s for 60 s, metrics over the last 30 s, each law on its own estimate of the "
    "well and the surface signals: compare.json, compare.md, plots.",
)
