"""Soak (not in CI): controller at 1 kHz and plant in realtime for ``--minutes`` (default 10).

Reports lateness percentiles and overruns of the controller loop, each process's resident
memory sampled every 10 s (growth from the second minute to the end, and over the second
half: it must stay flat), and the size of the traces.  The traces rotate every
``--rotate-minutes`` (the deploy configs: hourly).  Baseline for the memory figure: the
same processes' memory one minute in, and half-way, measured in this run (see
:func:`memory_growth` for what counts as flat).

Run: ``make bench-soak`` or ``.venv/bin/python benchmarks/bench_soak.py --minutes 10``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from hil.harness.session import HilSession
from hil.scenarios.scenario import scenario_from_mapping


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def memory_growth(samples: list[dict[str, float]], name: str) -> dict[str, Any]:
    """RSS from the first minute on: end against start, the second half alone, the slope.

    Flat means the second half of the run grows less than 0.5 % of the resident size: a
    load burst early on may leave a step (memory the allocator keeps for reuse), a leak
    keeps growing.  ``benchmarks/bench_trace_memory.py`` runs for hours of logging.
    """
    kept = [s for s in samples if s["t_s"] >= 60.0] or samples
    t_min = np.array([s["t_s"] for s in kept]) / 60.0
    rss = np.array([s[name] for s in kept])
    slope = float(np.polyfit(t_min, rss, 1)[0]) if len(kept) > 1 else 0.0
    first, last = float(rss[0]), float(rss[-1])
    half = float(rss[len(rss) // 2])
    return {
        "rss_mib_at_1min": first,
        "rss_mib_at_half": half,
        "rss_mib_at_end": last,
        "growth_mib": last - first,
        "growth_ratio": last / first,
        "second_half_growth_mib": last - half,
        "slope_mib_per_min": slope,
        "flat": abs(last - half) < 0.005 * half,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument(
        "--rotate-minutes", type=float, default=1.0, help="trace file rotation; 0: one file"
    )
    args = parser.parse_args()
    seconds = args.minutes * 60.0
    scenario = scenario_from_mapping(
        {
            # the plant outlives the sampling, so that no sample sees a peer on its way out
            "scenario": {"omega0": 10.0, "duration_s": seconds + 60.0},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {
                "sample_rate_hz": 1000.0,
                "latency_s": 0.05,
                "jitter_s": 0.002,
                "noise_rad_s": 0.02,
            },
            "loop": {"rate_hz": 1000.0, "mode": "realtime"},
        },
        "soak",
    )
    samples: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        # as deployed, with time compressed: rotating files (every minute instead of every
        # hour); no .npz of the true signals: the plant would keep them in memory
        rotating = {"rotate_minutes": args.rotate_minutes}
        overrides = {
            "plant": {
                "trace": {
                    "trace_path": "",
                    "rrd_path": str(out / "plant-{start}.rrd"),
                    **rotating,
                }
            },
            "controller": {"trace": {"rrd_path": str(out / "controller-{start}.rrd"), **rotating}},
        }
        with HilSession(scenario, "can", out, overrides=overrides) as run:
            pids = {name: run.services[name].process.pid for name in ("controller", "plant")}
            start = time.monotonic()
            while time.monotonic() - start < seconds:
                time.sleep(10.0)
                samples.append(
                    {
                        "t_s": time.monotonic() - start,
                        **{name: rss_mib(pid) for name, pid in pids.items()},
                    }
                )
            summary = run.finish()
        trace_bytes = {p.name: p.stat().st_size for p in sorted(out.glob("*.rrd"))}
    growth = {name: memory_growth(samples, name) for name in ("controller", "plant")}
    print(
        json.dumps(
            {
                "minutes": args.minutes,
                "timing": summary["timing"],
                "measurement_to_command_ms": summary["measurement_to_command_ms"],
                "stick_slip": summary["stick_slip"],
                "memory": growth,
                "rss_samples": samples,
                "trace_bytes": trace_bytes,
                "trace_mib_per_minute": sum(trace_bytes.values()) / 2**20 / args.minutes,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
