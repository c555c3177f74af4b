"""The driller's interfaces on the real services (realtime_demo, 100 Hz, wall clock):

* an OPC UA setpoint write (asyncua, an operator's session) to the control period that
  takes it: p50/p99/max, against the control period (the figure to reach: two periods);
* the same write to the web HMI showing it in headless Chromium: p50/max, against the
  status period (the status is made every ``status.rate_hz``; the figure: 0.5 s);
* the control loop's lateness with both servers serving and a browser watching, against
  the same scenario run just before with no HMI (the baseline, same length).

Run: ``make bench-hmi`` or ``.venv/bin/python benchmarks/bench_hmi.py [--writes N]
[--screenshot docs/img/hmi.png]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from asyncua import Client, ua

from hil.harness.browser import headless_chromium
from hil.harness.hmi import bench_hmi
from hil.harness.session import HilSession, free_port
from hil.scenarios.scenario import load_scenario


async def _write(url: str, user: str, password: str, value: float) -> float:
    """Connect as an operator, write the setpoint; when the write was answered."""
    client = Client(url)
    client.set_user(user)
    client.set_password(password)
    async with client:
        idx = await client.get_namespace_index("urn:stickslip:controller")
        node = client.get_node(f"ns={idx};s=StickSlipController.Setpoint")
        await node.write_value(ua.DataValue(ua.Variant(value, ua.VariantType.Double)))
        return time.monotonic()


def _shown_after(driver: Any, wanted: str, since: float, timeout: float = 3.0) -> float:
    while time.monotonic() - since < timeout:
        if driver.find_element("id", "setpoint-request").get_attribute("textContent") == wanted:
            return time.monotonic() - since
        time.sleep(0.005)
    return float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--writes", type=int, default=20)
    parser.add_argument("--screenshot", type=Path, default=None)
    args = parser.parse_args()
    logging.getLogger("asyncua").setLevel(logging.ERROR)
    values = [7.0 + 0.25 * (k % 5) for k in range(args.writes)]
    scenario = load_scenario("realtime_demo")
    seconds = 6.0 + 0.6 * args.writes  # the HMI run's length, about
    with tempfile.TemporaryDirectory(prefix="bench-hmi-base-") as folder:
        with HilSession(scenario, "zenoh", Path(folder), duration=seconds + 30.0) as run:
            time.sleep(seconds)
            run.finish()
        base = json.loads((Path(folder) / "controller_stats.json").read_text())
    with tempfile.TemporaryDirectory(prefix="bench-hmi-") as folder:
        out = Path(folder)
        overrides, hmi = bench_hmi(out, free_port(), free_port(), password="bench-only")
        duration = seconds + 60.0
        with HilSession(scenario, "zenoh", out, duration=duration, overrides=overrides) as run:
            time.sleep(4.0)
            with headless_chromium() as driver:
                driver.get(hmi.web_url)
                time.sleep(1.0)
                shown: list[float] = []
                for value in values:
                    answered = asyncio.run(_write(hmi.opcua_url, hmi.user, hmi.password, value))
                    shown.append(_shown_after(driver, f"{value:.2f}", answered))
                    time.sleep(0.3)
                if args.screenshot is not None:
                    args.screenshot.parent.mkdir(parents=True, exist_ok=True)
                    driver.save_screenshot(str(args.screenshot))
            run.finish()
        stats = json.loads((out / "controller_stats.json").read_text())
    delay = stats["operator"]["delay_ms"]
    period_ms = 10.0
    status_ms = 100.0
    lateness = stats["timing"]["lateness_ms"]
    baseline = base["timing"]["lateness_ms"]
    displayed = [s for s in shown if s == s]
    report = {
        "writes": args.writes,
        "opcua_write_to_control_period_ms": delay,
        "ratio_max_to_period": delay["max"] / period_ms,
        "web_shows_within_s": {
            "p50": statistics.median(displayed) if displayed else None,
            "max": max(displayed) if displayed else None,
            "missed": len(shown) - len(displayed),
        },
        "ratio_web_max_to_status_period": (max(displayed) * 1e3 / status_ms) if displayed else None,
        "loop_lateness_ms": lateness,
        "baseline_loop_lateness_ms": baseline,
        "ratio_lateness_p99_to_baseline": lateness["p99"] / baseline["p99"],
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
