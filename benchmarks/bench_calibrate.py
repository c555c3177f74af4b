"""How long ``stickslip calibrate`` takes on a 60 s log at 1 kHz (the paper's well with the
synthetic defects), against one replay of the same log (the unit of its refinement), both
measured in this run.  Prints each step's wall time, the whole run's, and the ratios; the
figure to meet is under 2 minutes on a 2-core machine.  Two runs: the log's own prior (the
direct fit within the log's scatter: no refinement), and a prior whose BHA inertia is 40 %
off with the string not identified (the refinement runs its replays).
Run: ``make bench-calibrate``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from hil.calibration.calibrate import FRICTION_KEYS, CalibrationRequest, calibrate
from hil.calibration.log_export import write_csv
from hil.calibration.replay import run_well
from hil.calibration.synthetic import Defects, synthetic_log
from rigkit.well import default_well


def _timed(request: CalibrationRequest) -> tuple[float, list[tuple[float, str]], int]:
    start = time.perf_counter()
    marks: list[tuple[float, str]] = []
    result = calibrate(request, lambda m: marks.append((time.perf_counter() - start, m)))
    replays = result.refinement.evaluations if result.refinement else 0
    return time.perf_counter() - start, marks, replays


def main() -> None:
    well = default_well()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "log.csv"
        write_csv(synthetic_log(well, 10.0, 60.0, 1000.0, Defects()), path)
        run_well(well, 1.0, 10.0)  # the kernels compiled (cached) before anything is timed
        start = time.perf_counter()
        run_well(well, 60.0, 10.0)
        replay = time.perf_counter() - start
        runs = {
            "own prior": CalibrationRequest(path, well),
            "BHA 40 % off, refined": CalibrationRequest(
                path,
                well.with_changes(bha_inertia_kg_m2=0.6 * well.bha_inertia_kg_m2),
                identify=(*FRICTION_KEYS, "string.top_damping_n_m_s"),
                refine="always",
            ),
        }
        print(f"one replay of the 60 s log: {replay:.3f} s")
        for name, request in runs.items():
            total, marks, replays = _timed(request)
            ratio = total / replay
            print(f"\n{name}: {total:.1f} s in all, {replays} replays, {ratio:.0f} x one replay")
            steps = [m for m in marks if not m[1].startswith("refinement replay")]
            for (t, message), (t_next, _) in zip(steps, [*steps[1:], (total, "")], strict=True):
                print(f"  {t_next - t:7.2f} s  {message}")
            print(f"  figure: under 120 s -> {'met' if total < 120.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
