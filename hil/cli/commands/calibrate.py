"""``stickslip calibrate`` and ``stickslip replay``: the emulator fitted to a rig's own log,
and a well replayed beside a log."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.args import EXIT_CHECK_FAILED, add_well, finite_float
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well

CHANNEL_HELP = (
    "CHANNEL=COLUMN[:UNIT]: the log's column holding a channel (time, bit_speed, "
    "surface_speed, surface_torque, torque_on_bit, wob) and its unit when the column's name "
    "does not say it (rad/s, rpm, N m, kN m, ft lbf, N, kN, klbf, s, ms); repeat per channel"
)


def _log_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, help="the log: .csv, .csv.gz, .mat, .las, .rrd, .asc or .blf")
    p.add_argument("--out", type=Path, required=True, help="folder to write into (made if missing)")
    p.add_argument(
        "--map", action="append", default=[], metavar="CHANNEL=COLUMN[:UNIT]", help=CHANNEL_HELP
    )
    add_well(p)


def calibrate_arguments(p: argparse.ArgumentParser) -> None:
    _log_arguments(p)
    p.add_argument(
        "--fit-window",
        default=None,
        metavar="A:B",
        help="the fit's window [s] (default: the log's first 70 %%)",
    )
    p.add_argument(
        "--holdout-window",
        default=None,
        metavar="A:B",
        help="the held-out window [s] (default: the rest)",
    )
    p.add_argument(
        "--identify",
        nargs="+",
        default=None,
        metavar="KEY",
        help="the well keys to fit (default: every key the log's channels identify)",
    )
    p.add_argument(
        "--wob-scaling",
        choices=("auto", "on", "off"),
        default="auto",
        help="scale the friction by the measured WOB (auto: when the log has one)",
    )
    p.add_argument(
        "--cutoff-hz",
        type=finite_float,
        default=20.0,
        help="the zero-phase low-pass for every channel",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    p.add_argument(
        "--refine",
        choices=("auto", "always", "off"),
        default="auto",
        help="the simulation-based refinement: auto (unless the direct fit is within the "
        "log's own scatter), always, or off",
    )


def _progress(command: str):  # type: ignore[no-untyped-def]
    start = time.monotonic()

    def show(message: str) -> None:
        print(
            f"{command}: {time.monotonic() - start:6.1f} s  {message}", file=sys.stderr, flush=True
        )

    return show


def run_calibrate(args: argparse.Namespace, well: Well) -> int | None:
    from hil.calibration.calibrate import CalibrationRequest, calibrate, parse_window
    from hil.calibration.channels import ChannelMap
    from hil.calibration.friction_fit import NoFitError
    from hil.calibration.report import write_calibration

    request = CalibrationRequest(
        log_path=args.log,
        prior=well,
        maps=[ChannelMap.parse(m) for m in args.map],
        fit_window=parse_window(args.fit_window, "--fit-window") if args.fit_window else None,
        holdout_window=parse_window(args.holdout_window, "--holdout-window")
        if args.holdout_window
        else None,
        identify=args.identify,
        wob_scaling={"auto": None, "on": True, "off": False}[args.wob_scaling],
        cutoff_hz=args.cutoff_hz,
        seed=args.seed,
        refine=args.refine,
    )
    progress = _progress("calibrate")
    try:
        calibration = calibrate(
            request, lambda m: None if m.startswith("refinement replay") else progress(m)
        )
    except NoFitError as exc:
        print(f"stickslip: no fit possible: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    data = write_calibration(calibration, args.out)
    progress(f"wrote {args.out}/well.toml, report.json, report.md, replay.csv and the figures")
    print(f"verdict: {data['fit']['verdict']}")
    return None


def replay_arguments(p: argparse.ArgumentParser) -> None:
    _log_arguments(p)
    p.add_argument(
        "--omega0",
        type=finite_float,
        default=None,
        help="the motor speed to replay at [rad/s] (default: from the log's surface "
        "channels, or its mean bit speed)",
    )
    p.add_argument(
        "--drive",
        choices=("mean", "log"),
        default="mean",
        help="the motor at omega0, or the speed the log's surface channels imply",
    )
    p.add_argument(
        "--window",
        default=None,
        metavar="A:B",
        help="the statistics' window [s] (default: the whole steady log)",
    )
    p.add_argument("--no-wob", action="store_true", help="hold the well's WOB instead of the log's")
    p.add_argument(
        "--cutoff-hz",
        type=finite_float,
        default=20.0,
        help="the zero-phase low-pass for every channel",
    )


def run_replay(args: argparse.Namespace, well: Well) -> None:
    from hil.calibration import figures as plots
    from hil.calibration.calibrate import parse_window
    from hil.calibration.channels import ChannelMap, LogError
    from hil.calibration.cleaning import clean
    from hil.calibration.cycles import cycle_periods, cycle_stats, relative_errors
    from hil.calibration.drill_log import load_log
    from hil.calibration.log_export import write_csv
    from hil.calibration.replay import omega0_of, replay_stats
    from hil.calibration.report import replay_table

    progress = _progress("replay")
    progress(f"reading {args.log}")
    log = load_log(args.log, [ChannelMap.parse(m) for m in args.map])
    if not log.has("bit_speed"):
        raise LogError(f"{args.log}: the log has no bit speed to replay beside")
    cleaned = clean(log, args.cutoff_hz)
    window = parse_window(args.window, "--window") if args.window else log.span
    if window[0] < log.span[0] - 1e-9 or window[1] > log.span[1] + 1e-9:
        raise LogError(
            f"--window {args.window} lies outside the log ({log.span[0]:g} to {log.span[1]:g} s)"
        )
    omega0 = args.omega0 if args.omega0 is not None else omega0_of(cleaned, well, window)
    progress(f"replaying at Omega0 = {omega0:.5g} rad/s ({args.drive})")
    log_stats = cycle_stats(cleaned, window)
    replay, replayed = replay_stats(cleaned, well, omega0, window, args.drive, not args.no_wob)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    write_csv(replay_table(replayed), out / "replay.csv")
    plots.overlay(cleaned, replayed, window, out / "overlay.png", f"{args.log}: log and replay")
    plots.period_histogram(
        cycle_periods(cleaned, window), cycle_periods(replayed, window), out / "periods.png"
    )
    summary = {
        "omega0": omega0,
        "drive": args.drive,
        "wob": "well" if args.no_wob or not log.has("wob") else "log",
        "window_s": list(window),
        "log": log_stats,
        "replay": replay,
        "errors": relative_errors(replay, log_stats),
    }
    write_json(summary, out / "replay.json")
    write_json(summary, None)


CALIBRATE = Command(
    "calibrate",
    "fit the emulator's well to a rig's log (friction, string, BHA, top) and replay it",
    calibrate_arguments,
    run_calibrate,
    description="Identify a well from a drilling log: the friction (4)-(5) on the slip phases, "
    "the string, BHA and top from the surface echo and the bit's equation of motion, refined on "
    "the stick-slip cycle statistics; writes well.toml, report.json, report.md, replay.csv and "
    "figures into --out.  Exit 2: the log or a flag cannot be used; 1: no fit possible.",
)
REPLAY = Command(
    "replay",
    "drive the emulator as a log's rig was and compare the stick-slip statistics",
    replay_arguments,
    run_replay,
)
