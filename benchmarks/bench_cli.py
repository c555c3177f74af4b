"""How fast ``stickslip`` starts, and how a shift-long ``simulate`` runs, as whole processes.

Start: each command's wall time (median of ``--repeats``), against ``python -c pass`` and
``python -c "import numpy"`` measured in the same run (the floor any command has).  Long
run: ``stickslip simulate --omega0 10 --duration D`` for D = 60 s and 3600 s: wall time,
peak resident memory (``wait4``'s ru_maxrss) and the simulated-to-wall ratio; the 60 s run
is the baseline for the fixed cost.  Bytecode caching is left on for the children (as on
a user's machine) whatever this shell says.

Run: ``make bench-cli``.  Targets: every command starts in under 0.3 s; one simulated hour
at least 3000x real time and under 300 MB.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

BIN = Path(sys.executable).parent
STICKSLIP = str(BIN / "stickslip")
START_COMMANDS = (
    ["--version"],
    ["constants"],
    ["hil", "scenarios"],
    ["simulate", "--help"],
    ["map", "--help"],
    ["montecarlo", "--help"],
    ["compare", "--help"],
    ["review", "--help"],
    ["demo", "--help"],
)


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def run_once(argv: list[str]) -> tuple[float, float]:
    """Wall seconds and peak RSS [MB] of one child process."""
    started = time.perf_counter()
    child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, env=environment())
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - started
    if status != 0:
        raise SystemExit(f"{' '.join(argv)}: exit status {status}")
    return wall, usage.ru_maxrss / 1024.0


def timed_runs(argv: list[str], repeats: int) -> tuple[float, float, float]:
    """Median and best wall seconds (the best is the cost with the least noise of this
    shared VM, as timeit takes it), and the peak RSS [MB]."""
    runs = [run_once(argv) for _ in range(repeats)]
    walls = [r[0] for r in runs]
    return statistics.median(walls), min(walls), max(r[1] for r in runs)


def median_run(argv: list[str], repeats: int) -> tuple[float, float]:
    median, _, rss = timed_runs(argv, repeats)
    return median, rss


def main() -> None:
    repeats = int(sys.argv[sys.argv.index("--repeats") + 1]) if "--repeats" in sys.argv else 5
    run_once([STICKSLIP, "--version"])  # write the bytecode caches first
    floor, _ = median_run([sys.executable, "-c", "pass"], repeats)
    numpy_floor, _ = median_run([sys.executable, "-c", "import numpy"], repeats)
    print(f"python -c pass: {floor:.3f} s; python -c 'import numpy': {numpy_floor:.3f} s")
    print("| command | start [s] | x import numpy | under 0.3 s |")
    print("|---|---|---|---|")
    for args in START_COMMANDS:
        wall, _ = median_run([STICKSLIP, *args], repeats)
        verdict = "yes" if wall < 0.3 else "NO"
        print(f"| stickslip {' '.join(args)} | {wall:.3f} | {wall / numpy_floor:.2f} | {verdict} |")
    print()
    print("| simulate --duration | wall median [s] | best [s] | x real time | peak RSS [MB] |")
    print("|---|---|---|---|---|")
    for duration in (60.0, 3600.0):
        argv = [STICKSLIP, "simulate", "--omega0", "10", "--duration", f"{duration:g}"]
        run_once(argv)  # the kernel's compiled cache, once
        median, best, rss = timed_runs(argv, max(5, repeats))
        print(
            f"| {duration:g} s | {median:.2f} | {best:.2f} | {duration / median:.0f}, "
            f"{duration / best:.0f} | {rss:.0f} |"
        )


if __name__ == "__main__":
    main()
