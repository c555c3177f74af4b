"""What signing and checking a top-drive command costs, against the control period.

Per command: the controller's unsigned encode (the baseline) and its signed one
(``signed_payload``); the gateway's decode and its decode plus the tag check
(``authentic`` on the bytes received, as the gateway checks them).  The figure is the
extra time of signing and checking, as a fraction of the 1 ms period of a 1 kHz loop (the
target: under 5 %), and the ratio of the signed path to the unsigned one, both measured in
this run, interleaved, best of ``--repeats``.

    .venv/bin/python benchmarks/bench_command_auth.py [--repeats N] [--commands N]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

from rigkit.command_auth import KEY_BYTES, TAG_BYTES, authentic, signed_payload
from rigkit.wire import TopDriveCommand

PERIOD_S = 1e-3  # 1 kHz


def _per_call(work: Callable[[int], object], n: int) -> float:
    started = time.perf_counter()
    for k in range(n):
        work(k)
    return (time.perf_counter() - started) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="rounds (default 7)")
    parser.add_argument("--commands", type=int, default=20_000, help="per round")
    args = parser.parse_args()
    key = bytes(range(KEY_BYTES))

    def command(k: int) -> TopDriveCommand:
        return TopDriveCommand(k, k, 10.0, 0, 1, 7, 0)

    signed_wire = signed_payload(command(1), key)
    unsigned_wire = command(1).encode()
    paths = {
        "encode": lambda k: command(k).encode(),
        "encode+sign": lambda k: signed_payload(command(k), key),
        "decode": lambda k: TopDriveCommand.decode(unsigned_wire),
        "decode+check": lambda k: authentic(
            TopDriveCommand.decode(signed_wire), key, signed_wire[:-TAG_BYTES]
        ),
    }
    best = dict.fromkeys(paths, float("inf"))
    for _ in range(args.repeats):
        for name, work in paths.items():
            best[name] = min(best[name], _per_call(work, args.commands))
    unsigned = best["encode"] + best["decode"]
    signed = best["encode+sign"] + best["decode+check"]
    for name, seconds in best.items():
        print(f"{name:<14} {seconds * 1e6:7.2f} us per command")
    print(
        f"signing and checking add {(signed - unsigned) * 1e6:.2f} us a command: "
        f"{(signed - unsigned) / PERIOD_S:.2%} of a 1 kHz period (target < 5 %); "
        f"signed / unsigned path ratio {signed / unsigned:.2f}"
    )


if __name__ == "__main__":
    main()
