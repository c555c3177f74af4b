"""One control period: validation, fallback and recovery, safety limits, break-away."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from controller.core import ControllerCore
from controller.laws.paper import PAPER_K0, PAPER_K1
from controller.laws.settings import LawSettings
from controller.safety import SafetySettings
from rigkit.well import default_well, sliding_bit_torque
from rigkit.wire import CommandSource

WELL = default_well()

MS = 1_000_000
PERIOD = 0.005
PERIOD_NS = 5_000_000


def _core(mode="product", setpoint=10.0, **safety):
    law = LawSettings(mode=mode, setpoint=setpoint)
    return ControllerCore(law, SafetySettings.unchecked(**safety), PERIOD)


def _feed(core, t0_ms, t1_ms, z=lambda t: 10.0, latency_ms=20):
    """Samples every 5 ms taken in [t0, t1) ms, arriving ``latency_ms`` later."""
    for t in range(t0_ms, t1_ms, 5):
        core.ingest(t * MS, z(t), (t + latency_ms) * MS)


def _steady_surface(core, now_ms, z):
    """The surface signals of a string turning steadily with the bit at ``z``: string-top
    speed z, surface torque T(z) of (4)-(5) (0 for a stuck bit), top drive z + T / c_a."""
    torque = float(sliding_bit_torque(WELL, z))
    top = z + torque / WELL.top_damping_n_m_s
    core.observe_surface(top, z, torque, now_ms * MS)


def _run(core, t0_ms, t1_ms, z=lambda t: 10.0, latency_ms=20, surface=True):
    """Ticks every 5 ms with samples arriving as they would (and, with ``surface``, the
    steady surface signals of the bit speed that the latest sample shows)."""
    results = []
    for now in range(t0_ms, t1_ms, 5):
        sample_t = now - latency_ms
        if sample_t >= 0:
            core.ingest(sample_t * MS, z(sample_t), now * MS)
        if surface:
            _steady_surface(core, now, z(max(sample_t, 0)))
        results.append(core.tick(now * MS))
    return results


def test_bad_measurements_are_refused_and_counted():
    core = _core()
    assert not core.ingest(0, math.nan, 0)
    assert not core.ingest(0, 1e6, 0)
    assert not core.ingest(10_000 * MS, 10.0, 0)  # from the future
    assert core.ingest(0, 10.0, 5 * MS)
    assert not core.ingest(0, 10.0, 6 * MS)  # duplicate
    assert not core.ingest(0, 10.0, 60_000 * MS)  # far too old
    r = core.rejected
    assert (r["non_finite"], r["out_of_range"], r["future"], r["duplicate"], r["too_old"]) == (
        1,
        1,
        1,
        1,
        1,
    )
    assert core.accepted == 1


def test_startup_holds_the_top_drive_until_the_delay_line_covers_t_minus_tau():
    core = _core()
    results = _run(core, 0, 1000, surface=False)
    assert all(r.source == CommandSource.STARTUP for r in results)  # no surface signals
    core = _core()
    core.set_initial_speed(12.0)
    results = _run(core, 0, 1000, z=lambda t: 12.0)
    first_feedback = next(i for i, r in enumerate(results) if r.source != CommandSource.STARTUP)
    # tau has to pass, less the actuation lead of half a period and one sample
    assert first_feedback * 5 >= 372 - 2.5 - 5
    held = 12.0 + float(sliding_bit_torque(WELL, 12.0)) / WELL.top_damping_n_m_s
    assert all(r.command == pytest.approx(held) for r in results[1:first_feedback])
    assert "feedback engaged" in results[first_feedback].events


def test_a_surface_law_runs_on_surface_signals_alone_and_falls_back_when_they_stop():
    core = _core(mode="softspeed", setpoint=8.0)
    for now in range(0, 2000, 5):
        _steady_surface(core, now, 8.0)
        result = core.tick(now * MS)
    assert result.source == CommandSource.FEEDBACK
    assert math.isnan(result.z_delayed)  # no downhole data is read, or invented
    silent = [core.tick(now * MS) for now in range(2000, 3000, 5)]
    assert silent[-1].source == CommandSource.FALLBACK
    assert any("no surface sample" in e for r in silent for e in r.events)


def test_paper_mode_is_law_26_when_clean():
    core = _core(mode="paper", max_acceleration=1e6)
    results = _run(core, 0, 2000, z=lambda t: 12.0 + 0.001 * t)
    last = results[-1]
    expected = 10.0 + PAPER_K0 * last.zdot_delayed + PAPER_K1 * (last.z_delayed - 10.0)
    assert last.command == pytest.approx(expected, abs=1e-9)
    assert last.zdot_delayed == pytest.approx(1.0, abs=1e-6)  # 0.001 rad/s per ms


def test_stale_data_falls_back_and_recovers_bumplessly():
    core = _core(max_acceleration=20.0)
    results = _run(core, 0, 3000)
    assert results[-1].source == CommandSource.FEEDBACK
    # the link dies for 2 s: no samples at all
    gap = [core.tick(now * MS) for now in range(3000, 5000, 5)]
    assert any(e.startswith("fallback") for r in gap for e in r.events)
    assert gap[-1].source == CommandSource.FALLBACK
    # the request held as a top-drive speed: the coupling c_a carries T(10) at steady state
    held = 10.0 + float(sliding_bit_torque(WELL, 10.0)) / WELL.top_damping_n_m_s
    assert gap[-1].command == pytest.approx(held, rel=1e-3)
    back = _run(core, 5000, 7000)
    assert any("feedback recovered" in r.events for r in back)
    commands = [r.command for r in gap + back]
    steps = [abs(b - a) for a, b in itertools.pairwise(commands)]
    assert max(steps) <= 20.0 * PERIOD + 1e-9


def test_saturation_and_rate_limit():
    core = _core(mode="paper", max_speed=12.0, max_acceleration=10.0)
    results = _run(core, 0, 3000, z=lambda t: 100.0)
    commands = [r.command for r in results]
    assert max(commands) <= 12.0
    steps = [abs(b - a) for a, b in itertools.pairwise(commands)]
    assert max(steps) <= 10.0 * PERIOD + 1e-12


def test_product_mode_ramps_a_stuck_bit_free_but_paper_mode_holds_it_stuck():
    product = _run(_core("product", setpoint=3.0, max_acceleration=1e6), 0, 3000, z=lambda t: 0.0)
    paper = _run(_core("paper", max_acceleration=1e6), 0, 3000, z=lambda t: 0.0)
    assert any("break-away" in e for r in product for e in r.events)
    assert any("stick detected" in e for r in product for e in r.events)
    assert product[-1].source == CommandSource.STALL_GUARD
    # a stuck bit with no torque at the top: the top drive launches the down-going wave
    # Omega c (BC (2)), which must reach at least the preload share of the break-away wave
    c = WELL.constants()
    breakaway_wave = c.static_torque / (2.0 * c.impedance)
    floor = 0.9 * breakaway_wave / c.top_transmission
    assert all(r.command >= floor - 1e-9 for r in product[-100:])
    ramp = [r.command for r in product[-200:]]
    assert all(b >= a for a, b in itertools.pairwise(ramp)) and ramp[-1] > ramp[0]
    # (26) literally: Omega = Omega0 (1 - K1) = 6.02 rad/s, below break-away
    assert paper[-1].command == pytest.approx(10.0 * (1 - 0.3984), abs=1e-9)


def test_product_mode_integrates_toward_the_requested_speed():
    core = _core("product", max_acceleration=1e6)
    results = _run(core, 0, 4000, z=lambda t: 8.0)  # bit slower than requested
    assert results[-1].command > results[len(results) // 2].command


def test_a_spoofed_surface_sample_cannot_jump_the_command_in_startup_or_fallback():
    """The limiter works from the last command published, whatever the source."""
    core = _core(max_acceleration=60.0)
    core.set_initial_speed(0.0)
    _steady_surface(core, 0, 0.0)
    first = core.tick(0)  # start-up, holding the top drive at 0
    assert first.source == CommandSource.STARTUP and first.command == 0.0
    core.observe_surface(120.0, 120.0, 0.0)  # a forged sample: the drive "is" at 120
    second = core.tick(5 * MS)
    assert 0.0 <= second.command <= 60.0 * PERIOD  # 0.3 rad/s at most, not 120
    # in fallback alike: feedback, then the link dies, then a forged sample
    _run(core, 5, 3000)
    gap = [core.tick(now * MS) for now in range(3000, 4000, 5)]
    assert gap[-1].source == CommandSource.FALLBACK
    before = gap[-1].command
    core.observe_surface(120.0, 120.0, 0.0)
    assert abs(core.tick(4000 * MS).command - before) <= 60.0 * PERIOD + 1e-12


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_law_that_gives_a_non_finite_command_latches_the_fallback():
    law = LawSettings(mode="paper", setpoint=10.0, tunings={"paper": {"k0": 1e307, "k1": 1e307}})
    core = ControllerCore(law, SafetySettings.unchecked(max_acceleration=1e6), PERIOD)
    results = _run(core, 0, 2000, z=lambda t: 200.0)  # K1 (z - 10) overflows to inf
    assert all(math.isfinite(r.command) for r in results)
    assert all(0.0 <= r.command <= SafetySettings().max_speed for r in results)
    latched = [
        e for r in results for e in r.events if e.startswith("fallback") and "non-finite" in e
    ]
    assert len(latched) == 1  # one event, no flood
    faults = [e for r in results for e in r.events if e.startswith("state:")]
    assert faults == ["state: engaging -> fault (the law gave a non-finite command (latched))"]
    assert results[-1].source == CommandSource.FALLBACK
    assert results[-1].command == pytest.approx(10.0)


def test_an_implausible_observer_falls_back_with_an_event():
    """Surface sensing: a string-top speed of 280 rad/s (a top drive within its range)
    makes the observed bit speed leave [bit_speed_min, bit_speed_max] = [-10, 250]; the
    controller falls back and says why."""
    law = LawSettings(mode="product", setpoint=5.0, sensing="surface")
    core = ControllerCore(law, SafetySettings(), PERIOD)
    results = []
    for now in range(0, 3000, 5):
        speed = 5.0 if now < 2000 else 280.0
        core.observe_surface(speed + 3.8, speed, 7600.0, now * MS)
        results.append(core.tick(now * MS))
    assert results[1900 // 5].source in (CommandSource.FEEDBACK, CommandSource.STALL_GUARD)
    assert results[-1].source == CommandSource.FALLBACK
    assert any("implausible" in e for r in results for e in r.events)


def test_a_spoofed_top_drive_speed_cannot_place_or_kick_the_command():
    """Realtime start: nothing is published until five measured speeds agree within
    1 rad/s; then a lone 120 rad/s sample moves the hold by nothing (the median of the
    last five), and a stream of them by at most max_acceleration * dt a period."""
    law = LawSettings(mode="product", setpoint=8.0)
    core = ControllerCore(
        law, SafetySettings(max_acceleration=60.0), PERIOD, silent_until_heard=True
    )
    t = 0
    for k in range(20):  # the real 10 rad/s and a spoofer's 120 rad/s, interleaved
        core.observe_surface(10.0 if k % 2 else 120.0, 10.0, 0.0, t)
        t += PERIOD_NS
        assert not core.tick(t).published
    for _ in range(5):
        core.observe_surface(10.0, 10.0, 0.0, t)
        t += PERIOD_NS
        result = core.tick(t)
    assert result.published and result.command == pytest.approx(10.0)
    core.observe_surface(120.0, 10.0, 0.0, t)
    t += PERIOD_NS
    assert core.tick(t).command == pytest.approx(10.0)
    commands = []
    for _ in range(10):
        core.observe_surface(120.0, 10.0, 0.0, t)
        t += PERIOD_NS
        commands.append(core.tick(t).command)
    steps = np.diff([10.0, *commands])
    assert np.all(steps <= 60.0 * PERIOD + 1e-9)
    core.observe_surface(1e6, 10.0, 0.0, t)  # outside any drive's range: ignored, counted
    assert core.implausible_surface == 1 and core.top_drive_speed == 120.0
