"""The head-to-head's speed: 7 controllers x 10 setpoints x 1 case, pool against one process.

Prints the wall time of ``stickslip compare``'s work with a process pool (one worker per
core) and in one process, both measured in this run and both compiling every law once
(about 0.5 s a law and process), and their ratio; the figure to meet is under 60 s with
the pool on a 2-core machine.  Run: ``make bench-compare``.
"""

from __future__ import annotations

import json
import os
import time

from hil.studies.compare import CONTROLLERS, SETPOINTS, run_compare
from rigkit.well import default_well


def _timed(workers: int) -> float:
    start = time.perf_counter()
    rows, _ = run_compare(default_well(), CONTROLLERS, SETPOINTS, ("nominal",), workers=workers)
    assert len(rows) == len(CONTROLLERS) * len(SETPOINTS)
    return time.perf_counter() - start


def main() -> None:
    cores = os.cpu_count() or 1
    pool = _timed(cores)  # first: the workers compile each law as a fresh CLI call does
    single = _timed(1)  # then one process, compiling each law once
    print(
        json.dumps(
            {
                "runs": len(CONTROLLERS) * len(SETPOINTS),
                "cores": cores,
                "pool_s": round(pool, 2),
                "one_process_s": round(single, 2),
                "pool_speedup": round(single / pool, 2),
                "target_s": 60.0,
                "met": pool < 60.0,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
