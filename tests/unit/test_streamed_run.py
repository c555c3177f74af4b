"""Runs of any length in bounded memory: blocks that change nothing, metrics accumulated
block by block that equal the metrics of the whole run, and decimated signals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hil.engines import simulate as simulate_module
from hil.engines import streamed as streamed_module
from hil.engines.simulate import EngineOptions, simulate
from hil.engines.streamed import streamed_run
from hil.evaluation.metrics import run_metrics
from hil.evaluation.running_metrics import RunningMetrics
from hil.scenarios.scenario import engagement
from hil.studies.compare import CASES
from hil.studies.names import CASE_NAMES

CASES_TO_RUN = [
    engagement(10.0, duration_s=12.0, tables={"scenario": {"disturbance": 0.9}}),
    engagement(10.0, "product", setpoint=5.0, duration_s=12.0, rate_hz=200.0),
    engagement(
        10.0,
        "softspeed",
        setpoint=5.0,
        duration_s=12.0,
        rate_hz=100.0,
        tables={"top_drive": {"inertia_kg_m2": 2900.0}},
    ),
]


@pytest.mark.parametrize("case", CASES_TO_RUN, ids=["open", "product", "softspeed_inertia"])
def test_small_blocks_give_the_run_of_one_block(well, monkeypatch, case):
    whole = simulate(case)
    monkeypatch.setattr(simulate_module, "CHUNK_STEPS", 997)  # blocks that end anywhere
    pieces = simulate(case)
    for name in ("bit_speed", "top_drive_speed", "surface_torque", "axial_y"):
        np.testing.assert_array_equal(getattr(pieces, name), getattr(whole, name))


def _blocks(n, sizes):
    edges = np.cumsum([0, *sizes])
    return [(a, b) for a, b in itertools.pairwise(edges) if a < n]


@pytest.mark.parametrize("requested", [8.0, 5.0, 10.0, None])
@pytest.mark.parametrize("window", [None, 3.0])
def test_running_metrics_are_the_whole_runs(well, requested, window):
    trace = simulate(
        engagement(10.0, "product", setpoint=8.0, duration_s=12.0), EngineOptions(every_step=True)
    )
    t, z, y, s = trace.t, trace.bit_speed, trace.axial_y, trace.surface_torque
    expected = run_metrics(t, z, y, s, requested, window)
    rng = np.random.default_rng(1)
    for _ in range(5):
        sizes = rng.integers(1, 4000, size=200)
        running = RunningMetrics(float(t[0]), float(t[-1]), requested, window)
        for a, b in _blocks(t.size, sizes):
            running.add(t[a:b], z[a:b], y[a:b], s[a:b])
        got = running.result()
        assert set(got) == set(expected)
        for key, value in expected.items():
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
            else:
                assert got[key] == value, key


def test_settling_that_ends_outside_the_band_or_at_a_block_edge():
    t = np.arange(10.0)
    z = np.array([0, 1, 9, 10, 10, 9, 10, 10, 10, 3.0])  # the last sample is out
    y = np.zeros(10)
    for split in range(1, 10):
        running = RunningMetrics(0.0, 9.0, 10.0)
        running.add(t[:split], z[:split], y[:split], y[:split])
        running.add(t[split:], z[split:], y[split:], y[split:])
        assert running.result()["settle_s"] is None
    z[-1] = 10.0  # now it settles after the 9.0 at t = 5: from t = 6
    for split in range(1, 10):
        running = RunningMetrics(0.0, 9.0, 10.0)
        running.add(t[:split], z[:split], y[:split], y[:split])
        running.add(t[split:], z[split:], y[split:], y[split:])
        assert running.result()["settle_s"] == 6.0


def test_a_long_run_keeps_signals_at_a_stride(well, monkeypatch):
    monkeypatch.setattr(streamed_module, "MAX_KEPT_ROWS", 1000)
    case = engagement(10.0, duration_s=6.0)
    metrics, signals, stride = streamed_run(case, None, True)
    full = simulate(case)
    assert stride == int(np.ceil(full.t.size / 1000))
    assert signals is not None and signals.t.size <= 1000
    np.testing.assert_array_equal(signals.bit_speed, full.bit_speed[::stride])
    np.testing.assert_allclose(signals.t, full.t[::stride], rtol=0, atol=1e-12)
    expected = run_metrics(full.t, full.bit_speed, full.axial_y, full.surface_torque, 10.0)
    assert metrics["stick_fraction"] == pytest.approx(expected["stick_fraction"], rel=1e-12)
    _, none, one = streamed_run(case, None, False)
    assert none is None and one == 1


def test_the_light_names_are_the_studies_names():
    assert tuple(CASES) == CASE_NAMES
