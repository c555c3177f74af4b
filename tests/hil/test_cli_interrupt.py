"""``stickslip hil run``: progress while it runs, and Ctrl-C stops it cleanly with the
summary of what ran."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import pytest

pytestmark = [pytest.mark.process]

# Ctrl-C's default action in the CLI, whatever this suite inherited: a shell that starts a
# job in the background (``cmd &`` without job control) ignores SIGINT for it, an ignored
# signal stays ignored across exec, and Python then installs no KeyboardInterrupt handler
AS_FROM_A_TERMINAL = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from hil.cli import main; sys.exit(main(sys.argv[1:]))"
)


def test_ctrl_c_stops_the_services_and_keeps_a_summary(tmp_path):
    out = tmp_path / "run"
    run = subprocess.Popen(
        [
            sys.executable,
            "-c",
            AS_FROM_A_TERMINAL,
            "hil",
            "run",
            "--scenario",
            "demo",
            "--mode",
            "realtime",
            "--transport",
            "zenoh",
            "--duration",
            "30",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(run.stderr), daemon=True)
    reader.start()
    # interrupted once it has said how far it is (a loaded machine starts the services late)
    deadline = time.monotonic() + 90.0
    while not any("stickslip hil: 5 of 30 s" in line for line in lines):
        assert run.poll() is None and time.monotonic() < deadline, "".join(lines)
        time.sleep(0.1)
    run.send_signal(signal.SIGINT)
    assert run.wait(timeout=60) == 130
    reader.join(timeout=10)
    err = "".join(lines)
    assert "Traceback" not in err and "stickslip: interrupted" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 0 < summary["controller"]["ticks"] < 30 * 100  # stopped well before the end
