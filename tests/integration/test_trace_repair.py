"""``stickslip repair``: a trace left by a SIGKILL, with no footer and its last message cut
short, made to pass ``rerun rrd verify`` with every complete message kept."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from hil.cli import main
from hil.review.repair import verifies
from hil.review.rrd import read_rrd
from rigkit.telemetry import TIMELINE

pytestmark = [pytest.mark.process]

WRITER = textwrap.dedent(
    """
    import os, sys, time
    import rerun as rr
    rr.init("torn", recording_id="torn-run")
    rr.save(sys.argv[1])
    for i in range(3000):
        rr.set_time(sys.argv[2], duration=i * 0.01)
        rr.log("plant/bit_speed", rr.Scalars(float(i)))
        if i % 100 == 0:
            rr.log("plant/events", rr.TextLog(f"event {i}"))
    time.sleep(1.0)
    os.kill(os.getpid(), 9)  # no footer, as a killed service leaves it
    """
)


def _killed_trace(path, cut: int = 0):
    run = subprocess.run(
        [sys.executable, "-c", WRITER, str(path), TIMELINE], env={"RERUN_ANALYTICS": "0"}
    )
    assert run.returncode != 0  # killed
    if cut:
        path.write_bytes(path.read_bytes()[:-cut])  # the last message cut short too
    assert not verifies(path)
    return read_rrd(path)


@pytest.mark.parametrize("cut", [0, 37])
def test_a_killed_services_trace_verifies_after_repair_with_what_it_held(tmp_path, capsys, cut):
    path = tmp_path / "controller.rrd"
    before = _killed_trace(path, cut)
    assert main(["repair", str(path)]) == 0
    said = capsys.readouterr().out
    assert said.startswith(f"{path}: repaired,") and "controller.torn.rrd" in said
    assert verifies(path) and (tmp_path / "controller.torn.rrd").is_file()
    after = read_rrd(path)
    assert after.damaged == [] and after.recording_ids == before.recording_ids
    assert after.events == before.events
    t0, v0 = before.series["plant/bit_speed"]
    t1, v1 = after.series["plant/bit_speed"]
    assert np.array_equal(t0, t1) and np.array_equal(v0, v1) and len(v1) > 1000
    # again: whole now, left alone
    assert main(["repair", str(path)]) == 0
    assert capsys.readouterr().out.strip().endswith("verifies already, left as it is")


SINK_WRITER = textwrap.dedent(
    """
    import os, sys, time
    from rigkit.telemetry import TraceSink
    sink = TraceSink(sys.argv[1], "killed-run", flush_rows=700, flush_interval_s=60.0)
    series = sink.series(["controller/command", "controller/u"])
    for i in range(2000):
        series.append(i * 1_000_000, [float(i), -float(i)])
    time.sleep(1.0)  # the two batches sent are in the file by now, the rest in the tail
    os.kill(os.getpid(), 9)
    """
)


def test_the_rows_a_killed_service_had_not_sent_come_back_from_its_tail(tmp_path, capsys):
    path = tmp_path / "controller.rrd"
    run = subprocess.run(
        [sys.executable, "-c", SINK_WRITER, str(path)], env={"RERUN_ANALYTICS": "0"}
    )
    assert run.returncode != 0
    assert len(read_rrd(path).series["controller/command"][0]) == 1400  # two batches
    assert main(["repair", str(path)]) == 0
    said = capsys.readouterr().out
    assert ", 1200 rows added from its tail;" in said  # 600 of each of the two series
    assert verifies(path) and (tmp_path / "controller.torn.rrd.tail").is_file()
    after = read_rrd(path)
    for j, name in enumerate(("controller/command", "controller/u")):
        t, v = after.series[name]
        assert np.array_equal(t, np.arange(2000) * 1_000_000)
        assert np.array_equal(v, (1.0 if j == 0 else -1.0) * np.arange(2000.0))


def test_a_tail_that_does_not_read_is_refused_and_the_trace_left_as_it_was(tmp_path, capsys):
    path = tmp_path / "controller.rrd"
    _killed_trace(path)
    (tmp_path / "controller.rrd.tail").write_bytes(b"garbage")
    before = path.read_bytes()
    assert main(["repair", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.rrd.tail: " in err[0] and "not a trace tail" in err[0]
    assert path.read_bytes() == before


def test_a_file_that_is_not_a_trace_is_refused_in_one_line(tmp_path, capsys):
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not a trace at all" * 10)
    assert main(["repair", str(junk)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"stickslip: error: {junk}: ")
    assert junk.read_bytes() == b"not a trace at all" * 10  # untouched
    assert main(["repair", str(tmp_path / "absent.rrd")]) == 2
