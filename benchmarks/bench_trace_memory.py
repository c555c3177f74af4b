"""Resident memory of the controller's runtime while it logs at 1 kHz to an ``.rrd`` file.

The runtime is driven in-process on a virtual clock (no services, no sleeping), so that
hours of 1 kHz logging take minutes.  Four variants, each in its own process, measured in
the same run: no trace at all (the baseline), the default trace (no footer), the trace
with a Rerun footer, whose chunk index the SDK keeps in memory until the file closes, and
the default trace rotated every minute of wall time (about a quarter of an hour of the
virtual clock here; the deploy configs rotate hourly).  Reported: RSS every
``--sample-minutes`` of virtual time, and each variant's growth from its first sample
after warm-up (a quarter of the run) to its end, in MiB, less the baseline's growth in
the same run, and as MiB per hour of logging.

Run: ``make bench-trace-memory`` (120 virtual minutes, about ten minutes here).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

VARIANTS = ("no_trace", "trace", "trace_with_footer", "trace_rotating")
TICK_NS = 1_000_000


def rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def drive(variant: str, minutes: float, sample_minutes: float, rrd_path: str) -> None:
    """One variant in this process: prints a JSON list of (virtual minute, RSS MiB)."""
    from controller.config import ControllerConfig
    from controller.laws.settings import LawSettings
    from controller.runtime import ControllerRuntime
    from controller.service_settings import LoopSettings
    from rigkit.telemetry import TraceSettings, TraceSink
    from rigkit.transport.channel import InMemoryChannel
    from rigkit.transport.links import MwdLinkSettings
    from rigkit.wire import BitMeasurement

    config = ControllerConfig(
        law=LawSettings(setpoint=30.0),
        loop=LoopSettings(mode="lockstep", rate_hz=1000.0),
        mwd=MwdLinkSettings(transport="zenoh"),
    )
    rotating = variant == "trace_rotating"
    trace = TraceSettings(
        rrd_path="" if variant == "no_trace" else rrd_path,
        recording_id="trace-memory",
        write_footer=variant == "trace_with_footer",
        rotate_minutes=1.0 if rotating else 0.0,
        keep_files=2 if rotating else 0,
    )
    mwd: InMemoryChannel[bytes] = InMemoryChannel()
    commands: InMemoryChannel[bytes] = InMemoryChannel()
    sink = TraceSink.from_settings(trace)
    runtime = ControllerRuntime(config, mwd, None, commands, sink)
    ticks = round(minutes * 60e3)
    every = max(1, round(sample_minutes * 60e3))
    samples: list[tuple[float, float]] = []
    t_ns = 0
    for k in range(1, ticks + 1):
        t_ns += TICK_NS
        mwd.send(BitMeasurement(t_ns - 50_000_000, k, 30.0, 0, 0).encode())
        runtime.poll_inputs(t_ns)
        runtime.step(t_ns, k)
        while commands.recv() is not None:
            pass
        if k % every == 0:
            samples.append((k / 60e3, rss_mib()))
    sink.close()
    print(json.dumps(samples))


def growth(samples: list[list[float]], minutes: float) -> float:
    kept = [rss for t, rss in samples if t >= minutes / 4.0]
    return kept[-1] - kept[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--minutes", type=float, default=60.0, help="virtual minutes")
    parser.add_argument("--sample-minutes", type=float, default=5.0)
    parser.add_argument("--variant", choices=VARIANTS, help=argparse.SUPPRESS)
    parser.add_argument("--rrd", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.variant:
        drive(args.variant, args.minutes, args.sample_minutes, args.rrd)
        return
    with tempfile.TemporaryDirectory() as tmp:
        runs = {
            variant: subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--variant",
                    variant,
                    "--minutes",
                    str(args.minutes),
                    "--sample-minutes",
                    str(args.sample_minutes),
                    "--rrd",
                    str(Path(tmp) / f"{variant}-{{start}}.rrd"),
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                text=True,
                env={
                    **os.environ,
                    "RERUN_ANALYTICS": "0",
                    "PYTHONPATH": str(Path(__file__).resolve().parents[1]),
                },
            )
            for variant in VARIANTS
        }
        samples = {variant: json.loads(run.communicate()[0]) for variant, run in runs.items()}
    base = growth(samples["no_trace"], args.minutes)
    report: dict[str, Any] = {"virtual_minutes": args.minutes, "variants": {}}
    for variant, series in samples.items():
        grown = growth(series, args.minutes)
        report["variants"][variant] = {
            "rss_mib": series,
            "growth_after_warm_up_mib": grown,
            "growth_minus_baseline_mib": grown - base,
            "growth_mib_per_hour_minus_baseline": (grown - base) / (0.75 * args.minutes) * 60,
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
