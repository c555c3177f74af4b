"""Every state the core can command from, with the bit away from the request, so that
each rule gives a different number: feedback read at t - tau + lead, extrapolation past
the newest sample, the hold on a short gap, each fallback target, anti-windup, and the
events and counts each state leaves. Expectations come from the signal and the well,
computed here, not from the core's own outputs."""

from __future__ import annotations

import itertools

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
TAU_S = LawSettings().tau  # the default well's, derived


def _core(mode="paper", setpoint=10.0, tuning=None, lead=-1.0, window=0.1, **safety):
    law = LawSettings(
        mode=mode,
        setpoint=setpoint,
        tunings={mode: tuning} if tuning else {},
        actuation_lead_s=lead,
        derivative_window_s=window,
    )
    safety.setdefault("max_acceleration", 1e6)
    return ControllerCore(law, SafetySettings.unchecked(**safety), PERIOD)


def _tick(core, now_ms, z, latency_ms=20.0, sample=True):
    """One 5 ms period: the sample taken ``latency_ms`` ago arrives (unless ``sample`` is
    False), the surface signals of a string turning at the bit's speed, then the tick."""
    taken = now_ms - latency_ms
    if sample and taken >= 0:
        core.ingest(round(taken * MS), z(taken), round(now_ms * MS))
    speed = z(max(taken, 0.0))
    torque = float(sliding_bit_torque(WELL, speed))
    core.observe_surface(speed + torque / WELL.top_damping_n_m_s, speed, torque, round(now_ms * MS))
    return core.tick(round(now_ms * MS))


def _run(core, t0_ms, t1_ms, z, **kw):
    return [_tick(core, t, z, **kw) for t in np.arange(t0_ms, t1_ms, 5.0)]


def ramp(t_ms):
    return 12.0 + 0.001 * t_ms  # rad/s, 1 rad/s^2: z' = 1


def _law_26(z, zdot, k0=PAPER_K0, k1=PAPER_K1, setpoint=10.0):
    return setpoint + k0 * zdot + k1 * (z - setpoint)


@pytest.mark.parametrize(("lead_s", "lead_ms"), [(-1.0, 2.5), (0.0, 0.0), (0.01, 10.0)])
def test_feedback_reads_z_at_t_minus_tau_plus_the_actuation_lead(lead_s, lead_ms):
    """Default lead: half a period (2.5 ms), so z(t - tau + lead) of the ramp."""
    core = _core(lead=lead_s)
    last = _run(core, 0, 2000, ramp)[-1]
    query_ms = 1995.0 - TAU_S * 1e3 + lead_ms
    assert last.source == CommandSource.FEEDBACK
    assert last.z_delayed == pytest.approx(ramp(query_ms), abs=1e-9)
    assert last.command == pytest.approx(_law_26(ramp(query_ms), 1.0), abs=1e-8)


def test_configured_gains_are_the_ones_applied():
    core = _core(tuning={"k0": -0.2, "k1": 0.5})
    last = _run(core, 0, 2000, ramp)[-1]
    z = ramp(1995.0 - TAU_S * 1e3 + 2.5)
    assert last.command == pytest.approx(_law_26(z, 1.0, -0.2, 0.5), abs=1e-8)


def test_latency_above_tau_extrapolates_the_newest_samples_and_commands_from_them():
    """Samples 15 ms later than t - tau + lead: the line through the newest window gives
    z there exactly (the ramp is straight) and z' = 1."""
    latency_ms = TAU_S * 1e3 - 2.5 + 15.0
    core = _core(max_extrapolation_s=0.05)
    results = _run(core, 0, 3000, ramp, latency_ms=latency_ms)
    last = results[-1]
    query_ms = 2995.0 - TAU_S * 1e3 + 2.5
    assert last.source == CommandSource.EXTRAPOLATED
    assert last.z_delayed == pytest.approx(ramp(query_ms), abs=1e-7)
    assert last.zdot_delayed == pytest.approx(1.0, abs=1e-6)
    assert last.command == pytest.approx(_law_26(ramp(query_ms), 1.0), abs=1e-6)
    assert core.source_counts["extrapolated"] > 400
    assert core.source_counts["feedback"] == 0


def test_a_gap_shorter_than_the_stale_timeout_holds_the_command():
    """No sample taken in [2.0, 2.3) s.  The samples after it have arrived by the time
    t - tau + lead enters it (0.3 s < tau - latency), so it is fresh; no fit bridges it
    (a 20 ms window widened four times reaches 40 ms): the command holds for the gap's
    0.3 s, then feedback resumes."""
    core = _core(window=0.02, stale_timeout_s=0.5)

    def sample(t_ms):
        return not (2000.0 <= t_ms - 20.0 < 2300.0)

    results = [_tick(core, t, ramp, sample=sample(t)) for t in np.arange(0, 4000, 5.0)]
    held = [r for r in results if r.source == CommandSource.HOLD]
    assert 0.3 / PERIOD - 2 <= len(held) <= 0.3 / PERIOD + 1
    assert len({r.command for r in held}) == 1  # one value: the command before the gap
    before = results[results.index(held[0]) - 1]
    assert before.source == CommandSource.FEEDBACK and held[0].command == before.command
    assert results[-1].source == CommandSource.FEEDBACK
    assert not any(e.startswith("fallback") for r in results for e in r.events)


def _lose_the_link(core, z, t_ms=3000):
    _run(core, 0, t_ms, z)
    return _run(core, t_ms, t_ms + 2000, z, sample=False)


def test_the_paper_law_falls_back_to_omega0_not_to_its_last_command():
    core = _core(mode="paper")
    z = lambda t: 6.0  # noqa: E731 - the bit far below Omega0 = 10
    gap = _lose_the_link(core, z)
    assert gap[0].command != pytest.approx(10.0, abs=0.1)  # (26) at z = 6 is not Omega0
    assert gap[-1].source == CommandSource.FALLBACK
    assert gap[-1].command == pytest.approx(10.0)


def test_the_product_law_falls_back_to_the_request_as_a_top_drive_speed():
    core = _core(mode="product", setpoint=10.0)
    gap = _lose_the_link(core, lambda t: 6.0)
    # the top-drive speed that carries the request's bit torque across c_a at steady state
    held = 10.0 + float(sliding_bit_torque(WELL, 10.0)) / WELL.top_damping_n_m_s
    assert gap[-1].source == CommandSource.FALLBACK
    assert gap[-1].command == pytest.approx(held, rel=1e-6)
    assert abs(gap[0].command - held) > 0.5  # not where the law was


@pytest.mark.parametrize("mode", ["paper", "product"])
def test_a_configured_fallback_speed_is_the_target_whatever_the_law(mode):
    core = _core(mode=mode, fallback_speed=4.0)
    gap = _lose_the_link(core, lambda t: 12.0)
    assert gap[-1].command == pytest.approx(4.0)
    events = [e for r in gap for e in r.events]
    assert any(e.startswith("fallback to 4 rad/s") for e in events)
    assert "state: active -> fallback" in " ".join(events)


def test_the_integrator_does_not_wind_up_while_the_command_is_saturated():
    """paper_pi: the bit held below the request for 20 s with the drive at max_speed; once
    it runs above the request the command leaves the limit within tau and a few periods.
    A wound-up integrator (K_i 0.3/s x 2 rad/s x 20 s = 12 rad/s) would hold it there
    for many seconds."""
    core = _core(mode="paper_pi", setpoint=10.0, max_speed=13.0)
    slow = _run(core, 0, 20_000, lambda t: 8.0)
    assert slow[-1].command == pytest.approx(13.0)
    fast = _run(core, 20_000, 24_000, lambda t: 12.0)
    left = next(i for i, r in enumerate(fast) if r.command < 13.0 - 1e-9)
    assert left * PERIOD <= TAU_S + 0.1


def test_the_product_law_integrates_nothing_while_saturated():
    """product: with the drive held at max_speed and the bit short of the request, the
    integral term stays where it was (zero from engagement)."""
    from controller.laws.product import S_I

    core = _core(mode="product", setpoint=10.0, max_speed=11.0)
    results = _run(core, 0, 20_000, lambda t: 8.0)
    assert results[-1].command == pytest.approx(11.0)
    assert core.law.state[S_I] == 0.0


def test_stick_slip_and_the_stall_guard_leave_their_events_and_counts():
    core = _core(mode="product", setpoint=5.0)
    z = lambda t: 0.0 if t < 3000 else 5.0  # noqa: E731 - stuck 3 s, then slipping
    results = _run(core, 0, 6000, z)
    events = [e for r in results for e in r.events]
    assert events.count("stick detected") == 1 and events.count("bit slipping again") == 1
    guarded = sum(r.source == CommandSource.STALL_GUARD for r in results)
    assert guarded == core.source_counts["stall_guard"] > 0
    assert sum(core.source_counts.values()) == len(results)
    sources = [r.source for r in results]
    first_free = next(
        i for i, (a, b) in enumerate(itertools.pairwise(sources)) if a == 3 and b == 0
    )
    # the guard ends when the delayed bit speed leaves the stick threshold: tau after the
    # slip, less the lead and the half window (50 ms) of the centred fit that sees it first
    assert 3000.0 + TAU_S * 1e3 - 2.5 - 55.0 <= (first_free + 1) * 5.0 <= 3000.0 + TAU_S * 1e3


def test_a_flood_of_implausible_jumps_stops_trusting_the_mwd_until_it_ends():
    """19 refused jumps within a second are faults and forgotten; the 20th makes the MWD
    untrusted (fallback, with the reason: no surface observer here to fall back on) until
    a second has passed without 20."""
    core = _core(mode="paper", mwd_plausibility_rad_s=0.0)
    _run(core, 0, 2000, ramp)

    def jumps(t_ms, count):
        for k in range(count):
            taken = t_ms - 20.0 + 0.01 * k
            core.ingest(round(taken * MS), 100.0, round(t_ms * MS))  # 88 rad/s in 20 ms

    jumps(2000.0, 19)
    assert core.rejected["implausible_jump"] == 19
    assert _tick(core, 2005.0, ramp).source == CommandSource.FEEDBACK
    jumps(2010.0, 1)
    fell = _tick(core, 2015.0, ramp)
    assert fell.source == CommandSource.FALLBACK
    assert any("the MWD jumps faster than a bit can turn" in e for e in fell.events)
    # the flood ends: once its 20 jumps are more than a second old, feedback again
    results = _run(core, 2020.0, 3100.0, ramp)
    back = next(i for i, r in enumerate(results) if r.source == CommandSource.FEEDBACK)
    assert 2020.0 + 5.0 * back == pytest.approx(3000.0, abs=10.0)
