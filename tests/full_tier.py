"""The full tier (``make test``, what CI runs): two pytest sessions side by side.

* ``services``: every test that starts processes (``-m process``), one after another: a
  service pair of one test never shares the machine with another test's;
* ``in-process``: everything else, beside it, with the process tests marked ``lockstep``
  (their services run in virtual time and measure nothing: as CPU-bound as an in-process
  study, and as harmless beside a realtime test), at the lowest priority (``nice`` 19): on a
  machine of two cores, the realtime runs beside it keep theirs.

Their lines are printed as they come, each behind its session's name; the exit status is
the worse of the two (0 only if both passed).  Extra arguments go to both sessions.  At the
end each session's failures and its closing line are printed again, so the last lines of a
long log say which test failed.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

SESSIONS = {
    "services": ["-m", "process and not lockstep"],
    "in-process": ["-m", "not process or lockstep"],
}
# the in-process session yields the CPU to the services': their realtime runs measure the
# wall clock (ticks, lateness, a tool clock), the in-process tests measure nothing of it
NICENESS = {"services": 0, "in-process": 19}


OUTCOME_PREFIXES = ("FAILED ", "ERROR ")


def _is_outcome(line: str) -> bool:
    """A failure of the short test summary, or pytest's closing ``=== ... in Ns ===`` line."""
    return line.startswith(OUTCOME_PREFIXES) or (
        line.startswith("=") and " in " in line and line.rstrip().endswith("=")
    )


def _relay(name: str, stream: object, lock: threading.Lock, outcome: list[str]) -> None:
    for line in iter(stream.readline, ""):  # type: ignore[attr-defined]
        if _is_outcome(line):
            outcome.append(line)
        with lock:
            sys.stdout.write(f"[{name}] {line}")
            sys.stdout.flush()


def _niced(increment: int) -> Callable[[], None]:
    """A child's start: its priority lowered by ``increment`` (0: as the parent's)."""

    def start() -> None:
        if increment:
            os.nice(increment)

    return start


def main(argv: list[str]) -> int:
    base = Path(tempfile.mkdtemp(prefix="stickslip-tests-"))
    lock = threading.Lock()
    running = []
    for name, selection in SESSIONS.items():
        command = [
            sys.executable,
            "-m",
            "pytest",
            *selection,
            f"--basetemp={base / name}",
            *argv,
        ]
        process = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            preexec_fn=_niced(NICENESS[name]),
        )
        outcome: list[str] = []
        relay = threading.Thread(
            target=_relay, args=(name, process.stdout, lock, outcome), daemon=True
        )
        relay.start()
        running.append((name, process, relay, outcome))
    codes = {}
    for name, process, relay, _ in running:
        codes[name] = process.wait()
        relay.join()
    for name, _, _, outcome in running:
        for line in outcome:
            sys.stdout.write(f"[{name}] {line}")
    # exit status 5: nothing selected (a narrowed run); not a failure of the other session
    worst = max((code for code in codes.values() if code != 5), default=0)
    print(f"full tier: {', '.join(f'{n} exit {c}' for n, c in codes.items())}")
    return worst


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
