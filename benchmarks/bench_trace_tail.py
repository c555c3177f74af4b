"""What keeping a trace's unsent rows in its tail file costs the control loop.

A :class:`~rigkit.telemetry.SeriesBuffer` of the controller's nine series takes rows into
plain arrays (the baseline) and into the memory-mapped tail (:mod:`rigkit.trace_tail`),
interleaved, best of ``--repeats`` rounds of ``--rows``; the batches go nowhere (what the
SDK does with them is the same either way).  Printed: each path's time a row, the extra
as a fraction of a 1 kHz control period, and the ratio tail / plain.

    .venv/bin/python benchmarks/bench_trace_tail.py [--repeats N] [--rows N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from rigkit.telemetry import SeriesBuffer
from rigkit.trace_tail import TraceTail, tail_path

PERIOD_S = 1e-3  # 1 kHz
PATHS = [f"controller/series_{k}" for k in range(9)]
FLUSH_ROWS = 2000


class _NoSink:
    flush_interval_s = 3600.0

    def send_block(self, paths: object, t_ns: object, values: object) -> None:
        pass


def _per_row(buffer: SeriesBuffer, rows: int) -> float:
    row = [1.0] * len(PATHS)
    started = time.perf_counter()
    for k in range(rows):
        buffer.append(k, row)
    return (time.perf_counter() - started) / rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="rounds (default 7)")
    parser.add_argument("--rows", type=int, default=100_000, help="per round")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        tail = TraceTail(tail_path(Path(folder) / "bench.rrd"), "bench")
        buffers = {
            "plain": SeriesBuffer(_NoSink(), PATHS, FLUSH_ROWS),  # type: ignore[arg-type]
            "tail": SeriesBuffer(
                _NoSink(),  # type: ignore[arg-type]
                PATHS,
                FLUSH_ROWS,
                tail.region(PATHS, FLUSH_ROWS),
            ),
        }
        best = dict.fromkeys(buffers, float("inf"))
        for _ in range(args.repeats):
            for name, buffer in buffers.items():
                best[name] = min(best[name], _per_row(buffer, args.rows))
        size = tail.path.stat().st_size
        tail.close()
    for name, seconds in best.items():
        print(f"{name:<6} {seconds * 1e9:6.0f} ns a row of {len(PATHS)} series")
    extra = best["tail"] - best["plain"]
    print(
        f"the tail adds {extra * 1e9:.0f} ns a row: {extra / PERIOD_S:.3%} of a 1 kHz period; "
        f"tail / plain {best['tail'] / best['plain']:.2f}; tail file {size / 1024:.0f} KiB"
    )


if __name__ == "__main__":
    main()
