"""``stickslip hil run``: progress while it runs, and Ctrl-C stops it cleanly with the
summary of what ran."""

from __future__ import annotations

import json
import signal
import subprocess
import time

from hil.harness.session import entry_point


def test_ctrl_c_stops_the_services_and_keeps_a_summary(tmp_path):
    out = tmp_path / "run"
    run = subprocess.Popen(
        [
            *entry_point("stickslip"),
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
    time.sleep(10.0)
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130
    assert "Traceback" not in err and "stickslip: interrupted" in err
    assert "stickslip hil: 5 of 30 s" in err  # progress while it ran
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 0 < summary["controller"]["ticks"] < 30 * 100  # stopped well before the end
