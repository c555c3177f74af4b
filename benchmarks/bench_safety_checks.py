"""What the MWD plausibility check costs: the demo scenario in process (plant and
controller runtime, virtual time), with the check and without, interleaved; the ratio of
the best times is the figure (the machine is shared: compare ratios, not times).

    .venv/bin/python benchmarks/bench_safety_checks.py [--repeats N]
"""

from __future__ import annotations

import argparse
import time

from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of each (default 5)")
    args = parser.parse_args()
    scenario = load_scenario("demo")
    times: dict[float, list[float]] = {0.0: [], 3.0: []}
    for _ in range(args.repeats):
        for tolerance in times:
            started = time.perf_counter()
            run_virtual(
                scenario, "can", overrides={"safety": {"mwd_plausibility_rad_s": tolerance}}
            )
            times[tolerance].append(time.perf_counter() - started)
    base, checked = min(times[0.0]), min(times[3.0])
    print(
        f"demo in process, best of {args.repeats}: without the check {base:.3f} s, "
        f"with it {checked:.3f} s, ratio {checked / base:.3f}"
    )


if __name__ == "__main__":
    main()
