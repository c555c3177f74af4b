"""The Rerun sink writes what it is given, with or without the chunk index (footer)."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from hil.review.report import review
from hil.review.rrd import read_rrd
from rigkit.telemetry import TraceSettings, TraceSink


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
    assert (tmp_path / "trace.rrd.tail").is_file()  # while it runs, the unsent rows
    sink.close()
    assert not (tmp_path / "trace.rrd.tail").exists()  # whole: no tail left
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
        monotonic=clock,
        keep_starts=0,  # the count rule alone here; the protections have their own test
        keep_min_age_s=0.0,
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
            # the SDK keeps every blueprint it sends: a rotating sink sends one, first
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
        str(tmp_path / "c-{start}.rrd"),
        "stuck",
        flush_rows=5,
        rotate_s=60.0,
        wall_clock=clock,
        monotonic=clock,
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


def test_rotation_follows_monotonic_time_and_never_overwrites(tmp_path):
    """The wall clock steps back a day mid-run: rotation goes on every 60 s of monotonic
    time, and the file whose name the stepped clock gives again is left as it was."""
    wall = FakeWallClock(1_800_000_000.0)  # 2027-01-15T08:00:00Z
    mono = FakeWallClock(100.0)
    evidence = tmp_path / "c-20270114T080000Z.rrd"  # a day earlier: an older incident
    evidence.write_bytes(b"evidence")
    sink = TraceSink(
        str(tmp_path / "c-{start}.rrd"),
        "steps",
        flush_rows=5,
        rotate_s=60.0,
        wall_clock=wall,
        monotonic=mono,
    )
    series = sink.series(["a"])
    for k in range(15):
        series.append(k, [float(k)])
        if k % 5 == 4:
            sink.flush()
            mono.now += 61.0
            wall.now = 1_800_000_000.0 - 86_400.0  # stepped back, and it stays there
    sink.close()
    assert [Path(f).name for f in sink.files] == [
        "c-20270115T080000Z.rrd",
        "c-20270114T080000Z-1.rrd",
        "c-20270114T080000Z-2.rrd",
    ]
    assert evidence.read_bytes() == b"evidence"
    values = [read_rrd(f).series["a"][1] for f in sink.files]
    assert [v.tolist() for v in values] == [[0, 1, 2, 3, 4], [5, 6, 7, 8, 9], [10, 11, 12, 13, 14]]


def test_retention_keeps_the_last_starts_and_young_files_whatever_keep_files_says(tmp_path):
    """Four starts that each wrote one file (a crash loop), keep_files = 1: the files of
    the last three starts stay; with an age limit every young file stays."""
    names = []
    for k in range(4):
        clock = FakeWallClock(1_800_000_000.0 + 3600.0 * k)
        sink = TraceSink(
            str(tmp_path / "c-{start}.rrd"),
            "crash",
            keep_files=1,
            wall_clock=clock,
            monotonic=clock,
            keep_starts=3,
            keep_min_age_s=0.0,
        )
        names.append(Path(sink.path).name)
        sink.close()
    assert sorted(p.name for p in tmp_path.glob("c-*.rrd")) == names[1:]
    clock = FakeWallClock(1_800_000_000.0 + 3600.0 * 4)
    young = TraceSink(
        str(tmp_path / "c-{start}.rrd"),
        "crash",
        keep_files=1,
        wall_clock=time.time,  # the files' real age: seconds
        monotonic=clock,
        keep_starts=0,
        keep_min_age_s=3600.0,
    )
    young.close()
    assert len(list(tmp_path.glob("c-*.rrd"))) == 4  # nothing younger than an hour goes


@pytest.mark.root
def test_a_full_disk_drops_rows_counted_and_the_trace_resumes_when_there_is_room(full_disk):
    mount, filler = full_disk
    mono = FakeWallClock(0.0)
    sink = TraceSink(
        str(mount / "c.rrd"), "full", flush_rows=10, monotonic=mono, min_free_bytes=64 << 10
    )
    assert sink.degraded and "No space left" in sink.degraded
    series = sink.series(["a"])
    for k in range(30):
        series.append(k, [float(k)])
    sink.flush()
    assert sink.rows_dropped == 30 and sink.stats()["rows_dropped"] == 30
    filler.unlink()  # room again; the next block after RETRY_S opens the file
    mono.now += TraceSink.RETRY_S + 1.0
    for k in range(30, 50):
        series.append(k, [float(k)])
    sink.close()
    assert sink.rows_dropped == 30 and not sink.degraded
    assert read_rrd(mount / "c.rrd").series["a"][1].tolist() == list(range(30, 50))


def test_a_torn_file_is_read_up_to_the_damage(tmp_path):
    path = tmp_path / "torn.rrd"
    sink = TraceSink(str(path), "torn", flush_rows=100)
    series = sink.series(["a"])
    for k in range(1000):
        series.append(k, [float(k)])
    sink.event(999, "last words")
    sink.close()
    whole = path.read_bytes()
    torn = tmp_path / "copy.rrd"
    torn.write_bytes(whole[:-10])  # cut short in its last message: a crash mid-write
    contents = read_rrd(torn)
    assert contents.series["a"][1].tolist() == list(range(1000))  # all before the tear
    ((damage),) = contents.damaged
    assert damage["path"] == str(torn) and damage["bytes_total"] == len(whole) - 10
    assert damage["bytes_read"] < len(whole) - 10
    assert torn.read_bytes() == whole[:-10]  # the evidence is left as it was
    half = tmp_path / "half.rrd"
    half.write_bytes(whole[: len(whole) // 2])
    values = read_rrd(half).series["a"][1]
    assert 0 < len(values) < 1000 and values.tolist() == list(range(len(values)))
    report, _ = review(torn)
    assert report["damaged"] == contents.damaged
