"""The full tier (``make test``, what CI runs): two pytest sessions side by side.

* ``services``: every test that starts processes (``-m process``), one after another: a
  service pair of one test never shares the machine with another test's;
* ``in-process``: everything else, beside it.

Their lines are printed as they come, each behind its session's name; the exit status is
the worse of the two (0 only if both passed).  Extra arguments go to both sessions.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
from pathlib import Path

SESSIONS = {
    "services": ["-m", "process"],
    "in-process": ["-m", "not process"],
}


def _relay(name: str, stream: object, lock: threading.Lock) -> None:
    for line in iter(stream.readline, ""):  # type: ignore[attr-defined]
        with lock:
            sys.stdout.write(f"[{name}] {line}")
            sys.stdout.flush()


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
            command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
        )
        relay = threading.Thread(target=_relay, args=(name, process.stdout, lock), daemon=True)
        relay.start()
        running.append((name, process, relay))
    codes = {}
    for name, process, relay in running:
        codes[name] = process.wait()
        relay.join()
    # exit status 5: nothing selected (a narrowed run); not a failure of the other session
    worst = max((code for code in codes.values() if code != 5), default=0)
    print(f"full tier: {', '.join(f'{n} exit {c}' for n, c in codes.items())}")
    return worst


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
