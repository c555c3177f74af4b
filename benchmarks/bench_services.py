"""Service timing: the controller at 1 kHz, measurement-to-command latency, lockstep speed.

Figures, each against a baseline measured in the same run on the same machine:

* controller at 1 kHz for ``--seconds`` (default 60) in realtime with Rerun logging on,
  MWD over Zenoh at 1 kHz with no emulated latency: lateness p50/p99/max, overruns,
  compute time per tick; baseline: a bare 1 kHz sleep loop on the same clock code (its
  ``late_fraction``, wakes more than 0.8 ms late, is what this VM's scheduling alone
  costs: the controller's overrun fraction is compared with it).
  Run twice: sharing both cores with the plant and the CAN bridge, and "pinned" as on a
  rig (the controller alone on core 1 at SCHED_FIFO 10, the plant on core 0);
* measurement-to-command latency (sample taken -> command published, so it includes the
  wait for the next tick) over Zenoh and over virtual CAN at 1 kHz;
* a 60 s scenario at 100 Hz in lockstep over Zenoh + virtual CAN: wall time; baseline:
  the same scenario through the in-process virtual loop (no processes, no transports).

Run: ``make bench-services`` or ``.venv/bin/python benchmarks/bench_services.py``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from hil.engines.virtual_loop import run_virtual
from hil.harness.session import HilSession, run_hil
from hil.scenarios.scenario import load_scenario, scenario_from_mapping
from rigkit.process.clock import MonotonicClock
from rigkit.process.stats import DurationHistogram

# a bare loop "overruns" when it wakes so late that a tick's typical compute would not fit
OVERRUN_MARGIN = 0.8


def bare_loop_lateness(seconds: float, rate_hz: float = 1000.0) -> dict[str, Any]:
    clock = MonotonicClock()
    period = int(1e9 / rate_hz)
    hist = DurationHistogram(resolution_s=1e-6, limit_s=1.0)
    deadline = clock.now_ns() + period
    end = deadline + int(seconds * 1e9)
    late = 0
    while deadline < end:
        clock.sleep_until(deadline)
        lateness = clock.now_ns() - deadline
        hist.add(lateness * 1e-9)
        late += lateness > OVERRUN_MARGIN * period
        deadline += period
    return {**hist.summary(), "late_fraction": late / hist.count}


PINNED = {
    "controller": {"loop": {"cpu_affinity": [1], "realtime_priority": 10}},
    "plant": {"loop": {"cpu_affinity": [0]}},
}


def one_khz(transport: str, seconds: float, out: Path, pinned: bool = False) -> dict[str, Any]:
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 40.0, "duration_s": seconds},
            "law": {"mode": "product", "setpoint": 30.0},
            "mwd": {"sample_rate_hz": 1000.0, "latency_s": 0.0},
            "loop": {"rate_hz": 1000.0, "mode": "realtime"},
        },
        f"bench-1khz-{transport}",
    )
    with HilSession(scenario, transport, out, overrides=PINNED if pinned else None) as run:
        run.wait_until_done()
        s = run.finish()
    return {
        "timing": s["timing"],
        "measurement_to_command_ms": s["measurement_to_command_ms"],
        "stick_slip": s["stick_slip"],
        "rrd_bytes": sum(Path(p).stat().st_size for p in s["rrd"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    report: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        report["baseline_bare_1khz_loop_lateness_ms"] = bare_loop_lateness(min(args.seconds, 20.0))
        report["controller_1khz_zenoh"] = one_khz("zenoh", args.seconds, root / "zenoh")
        report["controller_1khz_zenoh_pinned"] = one_khz(
            "zenoh", args.seconds, root / "zenoh-pinned", pinned=True
        )
        report["controller_1khz_can"] = one_khz("can", min(args.seconds, 20.0), root / "can")
        base = report["baseline_bare_1khz_loop_lateness_ms"]
        ctl = report["controller_1khz_zenoh"]["timing"]
        report["lateness_p99_ratio_to_bare_loop"] = ctl["lateness_ms"]["p99"] / base["p99"]
        report["overrun_fraction_ratio_to_bare_loop_late_fraction"] = {
            name: report[name]["timing"]["overrun_fraction"] / max(base["late_fraction"], 1e-9)
            for name in ("controller_1khz_zenoh", "controller_1khz_zenoh_pinned")
        }

        demo = load_scenario("demo")
        start = time.perf_counter()
        run_virtual(demo, "can")
        virtual_wall = time.perf_counter() - start
        lockstep = {}
        for transport in ("can", "zenoh"):
            s = run_hil(demo, transport, root / f"lockstep-{transport}")
            lockstep[transport] = {
                "run_wall_s": s["wall_s"]["run"],
                "startup_wall_s": s["wall_s"]["startup"],
            }
        report["lockstep_60s_at_100hz"] = {
            **lockstep,
            "baseline_in_process_virtual_loop_wall_s": virtual_wall,
            "ratio_can_to_in_process": lockstep["can"]["run_wall_s"] / virtual_wall,
            "target_wall_s": 12.0,
        }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
