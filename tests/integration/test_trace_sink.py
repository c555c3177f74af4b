"""The Rerun sink writes what it is given, with or without the chunk index (footer)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from rerun.chunk import RrdReader

from controller.config import TraceSettings
from controller.telemetry import TraceSink
from hil.review.report import review
from hil.review.rrd import read_rrd


@pytest.mark.parametrize("write_footer", [False, True])
def test_sink_round_trip(tmp_path, write_footer):
    path = tmp_path / "trace.rrd"
    settings = TraceSettings(
        rrd_path=str(path), recording_id="round-trip", flush_rows=7, write_footer=write_footer
    )
    sink = TraceSink.from_settings(settings)
    series = sink.series(["a", "b"])
    rng = np.random.default_rng(3)
    values = rng.normal(size=(100, 2))
    for k, row in enumerate(values):
        series.append(1_000_000 * k, row)
    sink.event(5_000_000, "something happened", "WARN")
    sink.close()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        contents = read_rrd(path)
    assert contents.recording_ids == ["round-trip"]
    for j, name in enumerate(("a", "b")):
        t_ns, v = contents.series[name]
        assert np.array_equal(t_ns, 1_000_000 * np.arange(100))
        assert np.array_equal(v, values[:, j])
    assert contents.events == [(5_000_000, "events", "WARN", "something happened")]

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        RrdReader(str(path))
    assert any("no footer" in str(w.message) for w in caught) is not write_footer


class FakeWallClock:
    def __init__(self, start: float):
        self.now = start

    def __call__(self) -> float:
        return self.now


def test_rotation_splits_the_trace_between_batches_and_keeps_the_newest_files(tmp_path):
    stale = tmp_path / "controller-20200101T000000Z.rrd"
    stale.write_bytes(b"an older run's file")
    unrelated = tmp_path / "controller-notes.rrd"
    unrelated.write_bytes(b"not a trace of this pattern")
    clock = FakeWallClock(1_800_000_000.0)
    sink = TraceSink(
        str(tmp_path / "controller-{start}.rrd"),
        "rotation",
        flush_rows=10,
        rotate_s=60.0,
        keep_files=4,
        wall_clock=clock,
    )
    sink.blueprint([("speeds", ["a"])])
    series = sink.series(["a"])
    for k in range(100):  # ten batches, a new file after every third
        series.append(k, [float(k)])
        if k % 10 == 9:
            sink.flush()
            clock.now += 20.0 if k % 30 != 29 else 25.0
    sink.event(95, "last words")
    sink.close()
    assert len(sink.files) == 4
    kept = sorted(tmp_path.glob("controller-2*.rrd"))
    assert [str(p) for p in kept] == sink.files
    assert not stale.exists() and unrelated.exists()
    report, contents = review(*reversed(kept))
    assert report["files"] == [str(p) for p in kept]
    values = contents.series["a"][1]
    assert np.array_equal(values, np.arange(100.0))
    assert [len(read_rrd(p).series["a"][1]) for p in kept] == [30, 30, 30, 10]
    for i, p in enumerate(kept):
        assert read_rrd(p).recording_ids == ["rotation"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # no footer: said once per file
            assert len(RrdReader(str(p)).blueprints()) == (1 if i == 0 else 0)
    assert read_rrd(kept[-1]).events[-1][3] == "last words"


def test_review_reads_text_logs_written_without_a_level(tmp_path):
    import rerun as rr

    rec = rr.RecordingStream("elsewhere", recording_id="foreign")
    rec.save(str(tmp_path / "foreign.rrd"))
    rec.set_time("sim_time", duration=np.timedelta64(7, "ns"))
    rec.log("events", rr.TextLog("no level given"))
    rec.flush()
    rec.disconnect()
    assert read_rrd(tmp_path / "foreign.rrd").events == [(7, "events", "", "no level given")]


def test_a_rotation_that_cannot_open_its_file_keeps_writing_the_current_one(tmp_path, caplog):
    clock = FakeWallClock(1_800_000_000.0)
    sink = TraceSink(
        str(tmp_path / "c-{start}.rrd"), "stuck", flush_rows=5, rotate_s=60.0, wall_clock=clock
    )
    opened = sink._rec.save

    def disk_full(path, **kwargs):
        raise RuntimeError("No space left on device")

    sink._rec.save = disk_full
    series = sink.series(["a"])
    for k in range(20):
        series.append(k, [float(k)])
        if k % 5 == 4:
            sink.flush()
            clock.now += 61.0
    sink._rec.save = opened
    sink.close()
    assert sink.files == [str(tmp_path / "c-20270115T080000Z.rrd")]
    assert sink.blocks_failed == 0
    assert np.array_equal(read_rrd(sink.files[0]).series["a"][1], np.arange(20.0))
    assert "cannot write" in caplog.text and "No space left" in caplog.text
