"""The Rerun sink writes what it is given, with or without the chunk index (footer)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from rerun.chunk import RrdReader

from controller.config import TraceSettings
from controller.telemetry import TraceSink
from hil.rrd import read_rrd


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
