"""The trace's tail file: the rows a series buffer has not yet sent, and the batch before,
read back oldest first; deleted when the sink closes whole."""

from __future__ import annotations

import numpy as np
import pytest

from rigkit.telemetry import SeriesBuffer
from rigkit.trace_tail import TraceTail, tail_path, tail_rows


class _Sink:
    """What a series buffer sends to: the batches, kept."""

    flush_interval_s = 3600.0

    def __init__(self):
        self.blocks = []

    def send_block(self, paths, t_ns, values):
        self.blocks.append((list(paths), t_ns, values))


def _buffer(tmp_path, capacity=10, paths=("a", "b")):
    tail = TraceTail(tail_path(tmp_path / "trace.rrd"), "run-1")
    sink = _Sink()
    return tail, sink, SeriesBuffer(sink, paths, capacity, tail.region(paths, capacity))


def _rows(k):
    return np.array([[float(i), -float(i)] for i in k])


def test_the_tail_holds_the_unsent_rows_and_the_last_batch_oldest_first(tmp_path):
    tail, sink, buffer = _buffer(tmp_path)
    for i in range(25):
        buffer.append(1000 * i, [float(i), -float(i)])
    assert [len(b[1]) for b in sink.blocks] == [10, 10]
    recording_id, (series,) = tail_rows(tail.path)
    assert recording_id == "run-1" and series.paths == ["a", "b"]
    assert np.array_equal(series.t_ns, 1000 * np.arange(10, 25))
    assert np.array_equal(series.values, _rows(range(10, 25)))
    # what was sent is what was held: the buffer's rows are the tail's
    assert np.array_equal(sink.blocks[1][2], _rows(range(10, 20)))


def test_a_block_of_rows_lands_in_the_tail_as_rows_one_by_one_do(tmp_path):
    tail, sink, buffer = _buffer(tmp_path, capacity=8)
    buffer.append_block(np.arange(21) * 5, _rows(range(21)))
    assert [len(b[1]) for b in sink.blocks] == [8, 8]
    _, (series,) = tail_rows(tail.path)
    assert np.array_equal(series.t_ns, np.arange(8, 21) * 5)
    assert np.array_equal(series.values, _rows(range(8, 21)))


def test_each_series_has_its_region_and_an_empty_one_reads_empty(tmp_path):
    tail = TraceTail(tail_path(tmp_path / "trace.rrd"), "run-2")
    sink = _Sink()
    first = SeriesBuffer(sink, ["a"], 4, tail.region(["a"], 4))
    SeriesBuffer(sink, ["x", "y", "z"], 3000, tail.region(["x", "y", "z"], 3000))
    for i in range(6):
        first.append(i, [float(i)])
    _, (a, xyz) = tail_rows(tail.path)
    assert np.array_equal(a.t_ns, np.arange(6)) and a.values.shape == (6, 1)
    assert xyz.paths == ["x", "y", "z"] and xyz.values.shape == (0, 3)


def test_closing_deletes_the_tail_and_moving_renames_it(tmp_path):
    tail, _, buffer = _buffer(tmp_path)
    buffer.append(1, [1.0, 2.0])
    moved = tmp_path / "next.rrd.tail"
    tail.move(moved)
    assert moved.is_file() and not (tmp_path / "trace.rrd.tail").exists()
    assert tail_rows(moved)[1][0].t_ns.tolist() == [1]
    tail.close()
    assert not moved.exists()


@pytest.mark.parametrize("junk", [b"", b"not a tail", b'{"format": "other"}'])
def test_a_file_that_is_not_a_tail_is_refused(tmp_path, junk):
    path = tmp_path / "x.rrd.tail"
    path.write_bytes(junk)
    with pytest.raises(ValueError, match="not a trace tail"):
        tail_rows(path)


def test_a_tail_cut_short_is_refused(tmp_path):
    tail, _, _ = _buffer(tmp_path)
    path = tail.path
    path.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(ValueError, match="cut short"):
        tail_rows(path)
