"""docs/wire.md's recording of a run's CAN bus and its decoding with cantools, run as
written in a scratch folder: the run records every frame, closes the file cleanly, says
so in summary.json, and the decoding reads the MWD tool's bit speed back in order."""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import can
import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.process]


def _blocks(language: str) -> list[str]:
    text = (ROOT / "docs" / "wire.md").read_text()
    section = text.split("## Recording the CAN bus, and decoding a recording", 1)[1]
    return [b.split("```", 1)[0] for b in section.split(f"```{language}\n")[1:]]


def test_the_docs_record_a_run_decode_it_and_replay_it_as_written(tmp_path):
    record, replay = _blocks("sh")
    (decode,) = _blocks("python")
    (tmp_path / "rigkit").symlink_to(ROOT / "rigkit")  # the DBC where the docs name it
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    done = subprocess.run(
        ["bash", "-ec", record], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "runs" / "can" / "summary.json").read_text())
    frames = list(can.LogReader(str(tmp_path / "runs" / "can.asc")))
    assert summary["can_log"] == {"path": "runs/can.asc", "frames": len(frames)}
    assert len(frames) > 500 and not any("Traceback" in line for line in done.stderr.splitlines())
    printed: list[tuple] = []
    cwd = Path.cwd()
    os.chdir(tmp_path)
    try:
        exec(decode, {"print": lambda *values: printed.append(values)})
    finally:
        os.chdir(cwd)
    speeds = [values[2] for values in printed if values[1] == "MWD_BitSpeed"]
    assert len(speeds) > 200 and all(math.isfinite(s["BitSpeed"]) for s in speeds)
    # the tool's counter, as its jittery link delivered it: forward, a frame now and then
    # lost or swapped with the next one
    steps = [(b["Sequence"] - a["Sequence"]) % 256 for a, b in itertools.pairwise(speeds)]
    assert all(1 <= step <= 10 or step == 255 for step in steps)
    assert steps.count(1) > len(steps) / 2
    assert {values[1] for values in printed} >= {"MWD_BitSpeed", "MWD_Loads", "MWD_ClockProbe"}
    # the replay: every recorded sample sent, taken by the controller, which engages on it
    done = subprocess.run(
        ["bash", "-ec", replay], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    out = tmp_path / "runs" / "replay"
    played = json.loads((out / "summary.json").read_text())
    samples = sum(1 for f in frames if f.arbitration_id == 0x101)
    assert played["replay"]["sent"] == played["replay"]["frames"] >= samples
    assert played["mode"] == "realtime" and played["transport"] == "can"
    stats = json.loads((out / "controller_stats.json").read_text())
    assert stats["tool_clock"]["method"] == "one_way"
    assert stats["accepted"] > 0.8 * samples and stats["sources"]["feedback"] > 0
    assert stats["alarms"]["feedback_lost"]["raised"] == 0
