"""Emulator speed: 60 s of simulated time at the default step, against the reference solver.

Prints wall time, real-time factor and the ratio to the slow reference PDE solver
(1)-(2), both measured in this run on this machine.  Run: ``make bench`` or
``.venv/bin/python benchmarks/bench_emulator.py``.
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

from hil.engines.simulate import EngineOptions, simulate
from hil.scenarios.scenario import engagement
from hil.studies.sweep import engagement_grid, sweep
from plant_emulator.reference import simulate_distributed
from rigkit.well import default_well

SIM_SECONDS = 60.0
REPEATS = 7


def _best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def main() -> None:
    well = default_well()
    every = EngineOptions(every_step=True)
    simulate(engagement(10.0, duration_s=1.0, well=well))  # compile / load the cache
    simulate(engagement(10.0, "paper", duration_s=1.0, well=well), every)
    results = {}
    for controller in ("none", "paper"):
        best, median = _best_of(
            lambda c=controller: simulate(
                engagement(10.0, c, duration_s=SIM_SECONDS, well=well), every
            ),
            REPEATS,
        )
        results[f"emulator_{controller}_60s_wall_s"] = {"best": best, "median": median}
    ref_seconds = 5.0
    start = time.perf_counter()
    simulate_distributed(well, 10.0, ref_seconds, segments=1000, courant=0.5)
    ref_wall_per_sim_s = (time.perf_counter() - start) / ref_seconds
    fast = results["emulator_none_60s_wall_s"]["median"] / SIM_SECONDS
    start = time.perf_counter()
    rows = sweep(
        engagement_grid(
            engagement(1.0, "paper", duration_s=SIM_SECONDS, well=well),
            np.linspace(5.0, 60.0, 100),
        ),
        every,
    )
    sweep_wall = time.perf_counter() - start
    report = {
        **results,
        "real_time_factor_open_loop": SIM_SECONDS / results["emulator_none_60s_wall_s"]["median"],
        "real_time_factor_closed_loop": SIM_SECONDS
        / results["emulator_paper_60s_wall_s"]["median"],
        "reference_wall_per_simulated_s": ref_wall_per_sim_s,
        "speedup_vs_reference": ref_wall_per_sim_s / fast,
        "sweep_100_scenarios_of_60s_wall_s": sweep_wall,
        "sweep_rows": len(rows),
        "target_60s_wall_s": 0.05,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
