"""``stickslip hil run | scenarios``: scenarios through the services as real processes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.cli.args import HelpfulParser, finite_float
from hil.cli.output import write_json
from hil.cli.registry import Command

if TYPE_CHECKING:
    from rigkit.well import Well


def arguments(p: argparse.ArgumentParser) -> None:
    hil_sub = p.add_subparsers(dest="hil_command", required=True, parser_class=HelpfulParser)
    q = hil_sub.add_parser("run", help="run one scenario: CAN server, plant and controller")
    q.add_argument("--scenario", default="demo", help="built-in name or TOML file")
    q.add_argument(
        "--mode",
        choices=("lockstep", "realtime"),
        default=None,
        help="override the scenario's [loop] mode",
    )
    q.add_argument(
        "--transport",
        choices=("can", "zenoh"),
        default="can",
        help="the MWD link: virtual CAN or Zenoh",
    )
    q.add_argument("--duration", type=finite_float, default=None, help="override [s]")
    q.add_argument("--out", type=Path, default=Path("runs/hil"), help="run directory")
    q.add_argument(
        "--hmi",
        action="store_true",
        help="serve the driller's interfaces on loopback: OPC UA on port 4840, the web HMI on "
        "http://127.0.0.1:8580/ (user driller, a password printed at start)",
    )
    q.add_argument("--hmi-users", type=Path, default=None, help="the HMI's users file (with --hmi)")
    q.add_argument(
        "--can-log",
        type=Path,
        default=None,
        metavar="FILE",
        help="record the CAN bus to FILE, .asc or .blf (python-can's formats; --transport can)",
    )
    q = hil_sub.add_parser(
        "replay",
        help="play a recording of the CAN bus back into the controller, against a plant",
    )
    q.add_argument("recording", type=Path, metavar="FILE", help="the recording: .asc or .blf")
    q.add_argument("--scenario", default="demo", help="the run it plays into: built-in or TOML")
    q.add_argument("--out", type=Path, default=Path("runs/replay"), help="run directory")
    q = hil_sub.add_parser("scenarios", help="list the built-in scenarios, a line each")
    q.add_argument("--json", action="store_true", help="print JSON instead of text")


def _scenarios(args: argparse.Namespace) -> Any:
    from hil.scenarios.library import scenario_catalogue

    catalogue = scenario_catalogue()
    if args.json:
        return [{"name": name, "description": text} for name, text in catalogue]
    width = max(len(name) for name, _ in catalogue)
    print("\n".join(f"{name:<{width}}  {text}" for name, text in catalogue))
    return None


def _run(args: argparse.Namespace) -> Any:
    from hil.harness.session import run_hil
    from hil.scenarios.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.can_log is not None:
        from hil.harness.can_capture import check_capture_path

        check_capture_path(args.can_log, args.transport)  # before any file is written
    if not args.hmi:
        return run_hil(
            scenario, args.transport, args.out, args.mode, args.duration, True, None, args.can_log
        )
    from hil.harness.hmi import bench_hmi

    had_folder = args.out.exists()
    overrides, hmi = bench_hmi(args.out, users_file=args.hmi_users)
    login = f"user {hmi.user}, password {hmi.password}" if hmi.password else "your users"
    print(
        f"stickslip hil: OPC UA {hmi.opcua_url}, web HMI {hmi.web_url} ({login})",
        file=sys.stderr,
        flush=True,
    )
    try:
        return run_hil(
            scenario,
            args.transport,
            args.out,
            args.mode,
            args.duration,
            True,
            overrides,
            args.can_log,
        )
    except Exception:
        # a run that never started leaves nothing behind: not the users file written for it
        if args.hmi_users is None and set(args.out.iterdir()) == {hmi.users_file}:
            hmi.users_file.unlink()
            if not had_folder:
                args.out.rmdir()
        raise


def _replay(args: argparse.Namespace) -> Any:
    from hil.harness.can_replay import replay_hil
    from hil.scenarios.scenario import load_scenario

    return replay_hil(args.recording, load_scenario(args.scenario), args.out, True)


def run(args: argparse.Namespace, well: Well) -> None:
    actions = {"scenarios": _scenarios, "replay": _replay, "run": _run}
    result = actions[args.hil_command](args)
    if result is not None:
        write_json(result, None)


COMMAND = Command("hil", "hardware-in-the-loop runs with real processes", arguments, run)
