"""What the router's audit costs: the router's CPU time per second of a secured closed
loop (the rig's shape: router, plant and controller over mutual TLS), with
``access.audit`` on against off, run in pairs in this run, and whether each loop stayed
stick-free.  The law is the product's, told the paper's well that the plant plays too (a
rig knows its string), the MWD bit speed (200 Hz, 50 ms late) and the surface signals a
rig has; the output says so.

    .venv/bin/python benchmarks/bench_router_audit.py [--pairs N] [--seconds S] [--rate HZ]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from hil.harness.session import HilSession, dump_toml
from hil.scenarios.scenario import scenario_from_mapping

TICKS_S = os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_S


def _run(audit: bool, seconds: float, rate_hz: float, out: Path) -> tuple[float, bool]:
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": seconds + 10.0},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
            "loop": {"rate_hz": rate_hz, "mode": "realtime"},
        },
        "audit",
    )
    session = HilSession(scenario, "zenoh", out, secure=True)
    assert session.router_cfg is not None
    session.router_cfg["access"] = {"audit": audit}
    (out / "router.toml").write_text(dump_toml(session.router_cfg))
    with session as run:
        pid = run.services["router"].process.pid
        time.sleep(2.0)
        before = _cpu_s(pid)
        time.sleep(seconds)
        used = _cpu_s(pid) - before
        summary = run.finish()
    return used / seconds, not summary["stick_slip"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=3, help="audit on/off pairs (default 3)")
    parser.add_argument("--seconds", type=float, default=15.0, help="measured per run")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz")
    args = parser.parse_args()
    print(
        "law: product at 8 rad/s, told the plant's well (the paper's table: a rig knows its "
        "string), fed back from the MWD (200 Hz, 50 ms late) through the router; the same "
        "in every run"
    )
    figures: dict[bool, list[float]] = {True: [], False: []}
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(args.pairs):
            for audit in (False, True) if k % 2 == 0 else (True, False):
                cpu, stick_free = _run(
                    audit, args.seconds, args.rate, Path(scratch) / f"{k}-{audit}"
                )
                figures[audit].append(cpu)
                state = "stick-free" if stick_free else "STICK-SLIP"
                side = "on " if audit else "off"
                print(f"pair {k + 1} audit {side}: router {cpu * 100:.2f} % of a core, {state}")
    on, off = (statistics.median(figures[a]) for a in (True, False))
    print(
        f"median router CPU: audit off {off * 100:.2f} %, on {on * 100:.2f} % of a core; "
        f"ratio {on / off:.2f}"
    )


if __name__ == "__main__":
    main()
