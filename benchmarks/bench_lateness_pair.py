"""The 1 kHz control loop's lateness against another checkout's: is a change's cost on the
loop within its budget (signed commands: p99 at most 10 % above the code before them)?

The same realtime run (the controller at 1 kHz with Rerun logging on, MWD over Zenoh at
1 kHz, the plant beside it: ``bench_services``' 1 kHz case) is made from each tree in
turn, ``--rounds`` times, interleaved so that the machine's drift falls on both alike;
printed: each run's lateness p50/p99/max, overrun fraction and compute time per tick, the
median lateness p99 and compute p50 of each tree and their ratios (this tree / the
baseline).  Both run with the MWD plausibility check off by default (``--plausibility``):
until it judged only samples whose reach the observer had seen, the check raised a false
alarm at this run's start and held the drive in fallback, a cheaper tick, for most of it.
The baseline is a checkout of the same project, e.g. ``git worktree add /tmp/base REV``;
both run on this environment's Python and packages, each tree first on ``PYTHONPATH``.

    .venv/bin/python benchmarks/bench_lateness_pair.py --baseline /tmp/base [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

RUN = """
import json, sys
from pathlib import Path
from hil.harness.session import HilSession
from hil.scenarios.scenario import scenario_from_mapping
scenario = scenario_from_mapping(
    {
        "scenario": {"omega0": 40.0, "duration_s": float(sys.argv[2])},
        "law": {"mode": "product", "setpoint": 30.0},
        "mwd": {"sample_rate_hz": 1000.0, "latency_s": 0.0},
        "loop": {"rate_hz": 1000.0, "mode": "realtime"},
        "safety": {"mwd_plausibility_rad_s": float(sys.argv[3])},
    },
    "bench-lateness",
)
with HilSession(scenario, "zenoh", Path(sys.argv[1])) as run:
    run.wait_until_done()
    summary = run.finish()
print(json.dumps(summary["timing"]))
"""


def one_run(tree: Path, seconds: float, plausibility: float) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as out:
        env = {**os.environ, "PYTHONPATH": str(tree), "RERUN_ANALYTICS": "0"}
        env.pop("NOTIFY_SOCKET", None)
        done = subprocess.run(
            [sys.executable, "-c", RUN, out, str(seconds), str(plausibility)],
            cwd=tree,
            env=env,
            capture_output=True,
            text=True,
            timeout=seconds + 120.0,
        )
    if done.returncode != 0:
        raise SystemExit(f"{tree}: the run failed: {done.stderr.strip().splitlines()[-1:]}")
    timing = json.loads(done.stdout.strip().splitlines()[-1])
    lateness, compute = timing["lateness_ms"], timing["compute_ms"]
    return {
        "p50": lateness["p50"],
        "p99": lateness["p99"],
        "max": lateness["max"],
        "overrun_fraction": timing["overrun_fraction"],
        "compute_p50": compute["p50"],
        "compute_p99": compute["p99"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="the other checkout")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=20.0, help="each run's length")
    parser.add_argument(
        "--plausibility",
        type=float,
        default=0.0,
        help="safety.mwd_plausibility_rad_s of both runs (default 0: off; see above)",
    )
    args = parser.parse_args()
    print(
        "law: product at 30 rad/s, told the plant's well (the paper's table: a rig knows its "
        "string), fed back from the MWD; the same in both trees"
    )
    trees = {"baseline": args.baseline.resolve(), "this": HERE}
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    for k in range(args.rounds):
        for name, tree in trees.items():
            runs[name].append(one_run(tree, args.seconds, args.plausibility))
            print(f"round {k + 1} {name:<8} " + json.dumps(runs[name][-1]), flush=True)
    for figure, what in (("p99", "lateness p99"), ("compute_p50", "compute per tick p50")):
        of = {name: statistics.median(r[figure] for r in done) for name, done in runs.items()}
        print(
            f"{what}, median of {args.rounds}: baseline {of['baseline']:.3f} ms, "
            f"this tree {of['this']:.3f} ms; ratio {of['this'] / of['baseline']:.2f}"
            + (" (budget 1.10)" if figure == "p99" else "")
        )


if __name__ == "__main__":
    main()
