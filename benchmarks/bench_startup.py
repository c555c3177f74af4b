"""Start-up of the CLI and of each service, against a baseline tree in the same run.

For each command, paired runs alternate the tree under test and the baseline (the same
virtual environment, the baseline's packages first on ``PYTHONPATH``), so that a drift of
the shared machine's speed hits both alike; the figure to quote is the median of the
ratios, tree / baseline (1.00: no slower).  The CLI commands are timed to exit; each
service (controller, plant, router) to the READY line it prints once set up, on a config
of loopback endpoints, then stopped with SIGTERM.

Run: ``.venv/bin/python benchmarks/bench_startup.py --baseline DIR [--pairs 7]``, DIR a
checkout of the baseline (e.g. ``git worktree add /tmp/base <commit>``).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

BIN = Path(sys.executable).parent
CLI_COMMANDS = (["--version"], ["constants"], ["hil", "scenarios"], ["simulate", "--help"])


def _env(baseline: Path | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["RERUN_ANALYTICS"] = "0"
    env.pop("NOTIFY_SOCKET", None)
    if baseline is not None:
        env["PYTHONPATH"] = str(baseline)
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def time_cli(args: list[str], baseline: Path | None) -> float:
    started = time.perf_counter()
    subprocess.run(
        [str(BIN / "stickslip"), *args], stdout=subprocess.DEVNULL, env=_env(baseline), check=True
    )
    return time.perf_counter() - started


def _service_config(name: str, folder: Path) -> str:
    port = _free_port()
    trace = f'[trace]\nrrd_path = "{folder}/{name}.rrd"\n'
    if name == "router":
        return (
            f'[zenoh]\nmode = "router"\nlisten = ["tcp/127.0.0.1:{port}"]\nconnect = []\n'
            "[access]\nenabled = false\n"
        )
    if name == "plant":
        return f'{trace}[zenoh]\nlisten = ["tcp/127.0.0.1:{port}"]\nconnect = []\n'
    return f'{trace}[zenoh]\nlisten = []\nconnect = ["tcp/127.0.0.1:{port}"]\n'


def time_service(name: str, baseline: Path | None) -> float:
    """Exec to the READY line, in seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config = folder / f"{name}.toml"
        config.write_text(_service_config(name, folder))
        started = time.perf_counter()
        child = subprocess.Popen(
            [str(BIN / f"stickslip-{name}"), "--config", str(config)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=_env(baseline),
            cwd=folder,
            start_new_session=True,
        )
        assert child.stdout is not None
        for line in child.stdout:
            if line.strip() == "READY":
                break
        ready = time.perf_counter() - started
        os.killpg(child.pid, signal.SIGTERM)
        child.wait(30)
        return ready


def paired(run: Callable[[Path | None], float], baseline: Path, pairs: int) -> dict[str, float]:
    run(None), run(baseline)  # bytecode and numba caches, once each
    ours, theirs, ratios = [], [], []
    for _ in range(pairs):
        a, b = run(None), run(baseline)
        ours.append(a)
        theirs.append(b)
        ratios.append(a / b)
    return {
        "tree_s": statistics.median(ours),
        "baseline_s": statistics.median(theirs),
        "ratio": statistics.median(ratios),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", type=Path, required=True, help="the baseline's checkout")
    parser.add_argument("--pairs", type=int, default=7, help="paired runs per command")
    args = parser.parse_args(argv)
    print("| start-up | tree [s] | baseline [s] | tree / baseline (median of pairs) |")
    print("|---|---|---|---|")
    for cli in CLI_COMMANDS:
        row = paired(lambda b, cli=cli: time_cli(cli, b), args.baseline, args.pairs)
        print(
            f"| stickslip {' '.join(cli)} | {row['tree_s']:.3f} | {row['baseline_s']:.3f} | "
            f"{row['ratio']:.2f} |"
        )
    for name in ("controller", "plant", "router"):
        row = paired(lambda b, n=name: time_service(n, b), args.baseline, args.pairs)
        print(
            f"| stickslip-{name} to READY | {row['tree_s']:.3f} | {row['baseline_s']:.3f} | "
            f"{row['ratio']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
