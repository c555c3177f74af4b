"""The controller core's paths that no closed loop is needed to reach: what it says when
feedback does not engage, every state change and its reason, the operator's actions and
the setpoint ramp, surface samples it must ignore, the MWD checks that end feedback
(stuck tool, jump flood, implausible against the surface), the fused observer's bias,
and the counters it reports.  Expectations come from the rule each path documents."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import pytest

from controller.core import ControllerCore
from controller.laws import LAWS, KernelLaw
from controller.laws.settings import LawSettings
from controller.operator import OperatorAction, OperatorSettings
from controller.safety import SafetySettings
from rigkit.events import EventKind, kind_of
from rigkit.well import default_well, sliding_bit_torque
from rigkit.wire import CommandSource

WELL = default_well()
MS = 1_000_000
PERIOD_MS = 5.0
SETPOINT = 10.0
TAU_MS = WELL.constants().tau * 1e3


def _core(
    mode="paper", sensing="mwd", operator=None, law=None, well=None, initial=None, **safety
) -> ControllerCore:
    law_settings = LawSettings(mode=mode, setpoint=SETPOINT, sensing=sensing, **(law or {}))
    safety.setdefault("max_acceleration", 1e6)
    return ControllerCore(
        law_settings,
        SafetySettings.unchecked(**safety),
        PERIOD_MS * 1e-3,
        initial_speed=initial,
        well=well,
        operator=operator,
    )


def _no_bit_speed(result) -> bool:
    """A period without a usable z(t - tau) traces NaN, never a stale or made-up number."""
    return math.isnan(result.z_delayed) and math.isnan(result.zdot_delayed)


def _surface(core: ControllerCore, t_ms: float, z: float) -> None:
    """The string turning rigidly at z: its top at z, the bit's torque at the top."""
    torque = float(sliding_bit_torque(WELL, z))
    core.observe_surface(z + torque / WELL.top_damping_n_m_s, z, torque, round(t_ms * MS))


@dataclass
class Script:
    """Ticks every 5 ms from ``t0_ms``; an MWD sample every ``every`` ticks, ``latency_ms``
    old, of value ``mwd(t)`` (None: none); the surface at ``surface(t)`` (None: silent)."""

    mwd: object = None
    surface: object = None
    every: int = 1
    latency_ms: float = 20.0


def _run(core: ControllerCore, t0_ms: float, t1_ms: float, script: Script):
    results = []
    n0 = round(t0_ms / PERIOD_MS)
    for n in range(n0, round(t1_ms / PERIOD_MS)):
        t = n * PERIOD_MS
        taken = t - script.latency_ms
        if script.mwd is not None and n % script.every == 0 and taken >= 0:
            core.ingest(round(taken * MS), script.mwd(taken), round(t * MS))
        if script.surface is not None:
            _surface(core, t, script.surface(t))
        results.append((t, core.tick(round(t * MS))))
    return results


def _events(results) -> list[tuple[float, str]]:
    return [(t, e) for t, r in results for e in r.events]


def _kinds(events) -> list[tuple[str, EventKind]]:
    """Each event's text with its kind (what the trace files it under)."""
    return [(str(e), kind_of(e)) for e in events]


OP, REFUSED = EventKind.OPERATOR, EventKind.REFUSED


def _steady(value=SETPOINT):
    return lambda t: value


# --- a start that does not engage says why, once, after 5 s -------------------------------


@pytest.mark.parametrize(
    ("mode", "script", "why"),
    [
        (
            "paper",
            Script(surface=_steady()),
            "no bit-speed sample accepted (link silent, or every sample refused)",
        ),
        ("product", Script(), "no surface sample (the top drive's speed and torque are silent)"),
        (
            "paper",
            Script(mwd=_steady(), surface=_steady(), latency_ms=600.0),
            f"samples arrive, none as recent as t - tau (latency above {TAU_MS:.0f} ms?)",
        ),
        (
            "paper",
            Script(mwd=_steady(), surface=_steady(), every=100),
            "no usable z(t - tau) (gap)",
        ),
    ],
    ids=["mwd-silent", "surface-silent", "late", "gap"],
)
def test_a_start_that_does_not_engage_says_why_once_after_five_seconds(mode, script, why):
    core = _core(mode)
    events = _events(_run(core, 0.0, 10_000.0, script))
    assert [e for _, e in events] == [
        f"feedback not engaged after 5 s: {why}; the drive holds its speed"
    ]
    assert 4_990.0 <= events[0][0] <= 5_010.0
    assert core.state == "engaging"
    assert core.counters()["startup_report"] == events[0][1]  # in the statistics too
    # filed in the trace with the fallbacks (controller/events/fallback)
    assert kind_of(events[0][1]) == EventKind.FALLBACK


def test_a_start_that_engages_in_time_says_nothing_of_it():
    core = _core()
    events = _run(core, 0.0, 10_000.0, Script(mwd=_steady(), surface=_steady()))
    assert not any("not engaged" in e for _, e in _events(events))
    assert core.counters()["startup_report"] == ""


def test_a_bit_exactly_at_the_stick_threshold_is_stuck():
    """Threshold 0 and a bit at exactly 0 throughout (the delay line's fit of zeros is
    exact, and never dips below): stuck."""
    core = _core(law={"stick_threshold": 0.0})
    events = _events(_run(core, 0.0, 2_000.0, Script(mwd=_steady(0.0))))
    assert ("stick detected", EventKind.STICK) in _kinds(e for _, e in events)


@pytest.mark.parametrize(("lo", "hi"), [(0.0, 12.0), (-8.0, 0.0)], ids=["min", "max"])
def test_an_observed_bit_speed_exactly_at_a_plausible_limit_is_fed_back(lo, hi):
    """The surface observer's bit, still: z = 0 exactly, at either limit of
    [bit_speed_min, bit_speed_max]: plausible, the law gets it."""
    core = _core(sensing="surface", bit_speed_min=lo, bit_speed_max=hi)
    results = _run(core, 0.0, 3_000.0, Script(surface=_steady(0.0)))
    assert results[-1][1].source == CommandSource.FEEDBACK
    assert results[-1][1].z_delayed == 0.0


# --- states and their reasons --------------------------------------------------------------


def test_every_state_change_is_an_event_with_its_reason():
    core = _core(mode="paper")
    live = Script(mwd=_steady(12.0), surface=_steady(12.0))
    said = _events(_run(core, 0.0, 1_000.0, live))
    assert ("state: engaging -> active (feedback)") in [e for _, e in said]
    assert (core.state, core.state_reason) == ("active", "feedback")
    # every state change filed as one (controller/events/state)
    changes = [e for _, e in said if str(e).startswith("state: ")]
    assert changes and all(kind_of(e) == EventKind.STATE for e in changes)
    silent = _events(_run(core, 1_000.0, 2_000.0, Script(surface=_steady(12.0))))
    texts = [e for _, e in silent]
    reason = "no sample after t - tau (link silent, or latency above tau)"
    assert f"state: active -> fallback ({reason})" in texts
    fell = (f"fallback to {SETPOINT:g} rad/s: {reason}", EventKind.FALLBACK)  # paper's Omega0
    assert fell in _kinds(texts)
    back = [e for _, e in _events(_run(core, 2_000.0, 3_000.0, live))]
    assert "state: fallback -> active (feedback)" in back
    assert ("feedback recovered", EventKind.STATE) in _kinds(back)
    core.standby = True
    held = _run(core, 3_000.0, 3_100.0, live)
    assert "state: active -> standby (another writer holds the drive)" in [
        e for _, e in _events(held)
    ]
    assert all(r.source == CommandSource.STARTUP for _, r in held)
    core.standby = False
    again = [e for _, e in _events(_run(core, 3_100.0, 3_200.0, live))]
    assert "state: standby -> active (feedback)" in again


@pytest.fixture
def nan_law():
    """A law whose target is not a number: the core must latch the fallback."""

    @dataclass(frozen=True)
    class NoTuning:
        pass

    class NanLaw(KernelLaw):
        name = "nan-for-test"
        Tuning = NoTuning

        @staticmethod
        def pack(tuning, context):
            return (context.setpoint,)

        @staticmethod
        def update(p, s, z, zdot, v, tq, dt):
            return math.nan

        @staticmethod
        def engage(p, s, command, z, zdot, v, tq):
            return None

    LAWS[NanLaw.name] = NanLaw
    yield NanLaw.name
    del LAWS[NanLaw.name]


def test_a_non_finite_law_latches_a_fault_at_the_fallback_speed(nan_law):
    core = _core(mode=nan_law, fallback_speed=7.0)
    results = _run(core, 0.0, 2_000.0, Script(mwd=_steady(), surface=_steady()))
    texts = [e for _, e in _events(results)]
    reason = "the law gave a non-finite command (latched)"
    assert (f"fallback to 7 rad/s: {reason}", EventKind.FALLBACK) in _kinds(texts)
    assert f"state: engaging -> fault ({reason})" in texts
    latched = [r for _, r in results if r.source == CommandSource.FALLBACK]
    assert latched and all(r.command == 7.0 and r.u == 0.0 for r in latched)
    assert results[-1][1].source == CommandSource.FALLBACK  # samples keep coming: still latched
    assert core.counters()["non_finite_targets"] == 0  # the core never passed it on
    assert (core.state, core.state_reason) == ("fault", reason)


# --- the operator ----------------------------------------------------------------------------


def test_a_new_setpoint_ramps_at_the_operators_rate_and_stops_on_it():
    core = _core(operator=OperatorSettings(setpoint_rate_rad_s2=0.5))
    assert _kinds(core.apply(OperatorAction(setpoint=12.0))) == [
        ("operator: setpoint 12 rad/s", OP)
    ]
    live = Script(mwd=_steady(), surface=_steady())
    _run(core, 0.0, 1_000.0, live)
    assert core.setpoint == pytest.approx(10.5, abs=1e-9)  # 200 periods of 2.5 mrad/s
    _run(core, 1_000.0, 5_000.0, live)
    assert core.setpoint == 12.0
    core.apply(OperatorAction(setpoint=11.0))
    _run(core, 5_000.0, 6_000.0, live)
    assert core.setpoint == pytest.approx(11.5, abs=1e-9)  # down at the same rate


def test_an_action_outside_what_the_operator_may_do_is_refused_and_changes_nothing():
    core = _core(operator=OperatorSettings(max_setpoint_rad_s=30.0, laws=["product"]))
    (said,) = core.apply(OperatorAction(setpoint=31.0))
    assert said == "operator: refused setpoint 31 rad/s: setpoint 31.0 outside [0.5, 30] rad/s"
    assert kind_of(said) == REFUSED
    (said,) = core.apply(OperatorAction(law="softtorque"))
    assert said.startswith("operator: refused law softtorque: law 'softtorque' not allowed")
    assert kind_of(said) == REFUSED
    assert core.setpoint_target == SETPOINT and core.settings.mode == "paper"


def test_a_law_switch_keeps_the_request_and_engages_the_new_law_bumplessly():
    core = _core(operator=OperatorSettings(laws=["product"]))
    live = Script(mwd=_steady(), surface=_steady())
    _run(core, 0.0, 1_000.0, live)
    assert _kinds(core.apply(OperatorAction(law="paper"))) == [
        ("operator: law paper already in use", OP)
    ]
    core.apply(OperatorAction(setpoint=11.0))
    _run(core, 1_000.0, 1_500.0, live)  # half way up the ramp
    before = core.command
    assert _kinds(core.apply(OperatorAction(law="product"))) == [("operator: law product", OP)]
    assert core.law.name == "product" and core.settings.mode == "product"
    assert core.setpoint == pytest.approx(10.25, abs=1e-9) and not core.engaged
    (_t, first), *_ = _run(core, 1_500.0, 1_505.0, live)
    assert ("feedback engaged", EventKind.STATE) in _kinds(first.events)
    assert first.command == pytest.approx(before, abs=0.05)


def test_hand_back_and_engage_each_once():
    core = _core(fallback_speed=6.0)
    live = Script(mwd=_steady(), surface=_steady())
    _run(core, 0.0, 1_000.0, live)
    assert _kinds(core.apply(OperatorAction(engage=True))) == [("operator: engage: already so", OP)]
    assert _kinds(core.apply(OperatorAction(engage=False))) == [
        ("operator: hand back, the drive to 6 rad/s", OP)
    ]
    assert _kinds(core.apply(OperatorAction(engage=False))) == [
        ("operator: hand back: already so", OP)
    ]
    handed = _run(core, 1_000.0, 1_100.0, live)
    assert all(r.source == CommandSource.DISENGAGED and r.command == 6.0 for _, r in handed)
    assert "state: active -> standby (handed back)" in [e for _, e in _events(handed)]
    assert _kinds(core.apply(OperatorAction(engage=True))) == [("operator: engage", OP)]
    back = _run(core, 1_100.0, 1_200.0, live)
    assert back[0][1].source == CommandSource.FEEDBACK


# --- surface samples -----------------------------------------------------------------------


def test_surface_samples_the_core_must_not_take():
    core = _core(mode="product")
    core.observe_surface(math.nan, 5.0, 100.0, 0)
    core.observe_surface(5.0, math.inf, 100.0, 0)
    assert core.top_drive_speed is None and core.last_surface_ns is None
    core.observe_surface(300.5, 5.0, 100.0, 0)  # beyond the drive's range
    core.observe_surface(-50.5, 5.0, 100.0, 0)
    assert core.counters()["implausible_surface"] == 2 and core.top_drive_speed is None
    core.observe_surface(-50.0, 5.0, 100.0, None)  # at the range's ends, but undated
    assert core.top_drive_speed == -50.0
    core.observe_surface(300.0, 5.0, 100.0, None)
    assert core.top_drive_speed == 300.0 and core.last_surface_ns is None
    assert core.surface_silent(0)
    core.observe_surface(4.0, 5.0, 100.0, 7 * MS)
    assert core.last_surface_ns == 7 * MS
    assert not core.surface_silent(7 * MS + 500 * MS)
    assert core.surface_silent(7 * MS + 500 * MS + 1)


def test_the_initial_speed_is_saturated_and_held_until_feedback():
    core = _core(max_speed=50.0)
    core.set_initial_speed(80.0)
    assert core.command == 50.0 and core.top_drive_speed == 80.0
    (_, first), *_ = _run(core, 0.0, 5.0, Script())
    assert first.command == 50.0 and first.source == CommandSource.STARTUP


# --- the MWD checks: distrust, and surface sensing instead -----------------------------------


def test_an_mwd_stuck_on_one_value_while_the_surface_moves_ends_feedback():
    core = _core(mwd_plausibility_rad_s=0.0)
    moving = Script(mwd=_steady(12.0), surface=lambda t: 12.0 + 0.001 * t)  # 1 rad/s^2
    results = _run(core, 0.0, 4_000.0, moving)
    reason = "the MWD repeats one value while the surface moves (tool stuck)"
    lost = [t for t, e in _events(results) if e.endswith(reason)]
    assert lost and 2_000.0 <= lost[0] <= 2_100.0  # 2 s of one value, the surface 2 rad/s on
    assert core.counters()["mwd_stuck"] is True
    assert all(_no_bit_speed(r) for t, r in results if t >= lost[0])
    still = _core(mwd_plausibility_rad_s=0.0)
    _run(still, 0.0, 4_000.0, Script(mwd=_steady(12.0), surface=_steady(12.0)))
    assert still.state == "active" and still.counters()["mwd_stuck"] is False


@pytest.mark.parametrize(("jumps", "lost"), [(19, False), (20, True)])
def test_twenty_implausible_jumps_within_a_second_end_feedback(jumps, lost):
    core = _core(mwd_plausibility_rad_s=0.0)
    live = Script(mwd=_steady(), surface=_steady())
    _run(core, 0.0, 1_000.0, live)
    for k in range(jumps):  # forged samples 40 rad/s off, between the real ones
        t = 1_000.0 + 40.0 * k
        core.ingest(round((t - 17.0) * MS), SETPOINT + 40.0, round(t * MS))
        _run(core, t, t + 40.0, live)
    assert core.rejected["implausible_jump"] == jumps
    reason = "the MWD jumps faster than a bit can turn (forged or faulty samples)"
    assert (core.state == "fallback") is lost
    if lost:
        assert core.state_reason == reason
        assert _no_bit_speed(core.tick(round(1_000.0 + 40.0 * jumps + 40.0) * MS))


CONTRADICTS = "the MWD contradicts the surface signals (forged or faulty samples)"


def _on_surface_sensing(core: ControllerCore, results, z: float) -> None:
    """Fed back from surface sensing, said once: the law reads the observer's bit (``z``)."""
    said = [e for _, e in _events(results) if e.startswith("bit speed from surface sensing")]
    assert said == [f"bit speed from surface sensing: {CONTRADICTS}"]
    assert kind_of(said[0]) == EventKind.FALLBACK
    assert core.state == "active" and core.counters()["mwd_distrusted"] == "mwd_implausible"
    assert results[-1][1].source == CommandSource.FEEDBACK
    assert results[-1][1].z_delayed == pytest.approx(z, abs=0.05)


def test_a_flood_of_jumps_gives_way_to_surface_sensing_with_the_check_on():
    core = _core(mwd_plausibility_rad_s=3.0)
    live = Script(mwd=_steady(8.0), surface=_steady(8.0))
    _run(core, 0.0, 2_000.0, live)
    results = []
    for k in range(20):  # forged samples 40 rad/s off, between the real ones
        t = 2_000.0 + 40.0 * k
        core.ingest(round((t - 17.0) * MS), 48.0, round(t * MS))
        results += _run(core, t, t + 40.0, live)
    jumps = "the MWD jumps faster than a bit can turn (forged or faulty samples)"
    said = [e for _, e in _events(results) if e.startswith("bit speed from surface sensing")]
    assert said == [f"bit speed from surface sensing: {jumps}"]
    assert core.state == "active" and core.counters()["mwd_distrusted"] == "mwd_jumps"
    assert results[-1][1].z_delayed == pytest.approx(8.0, abs=0.05)


def test_an_mwd_far_from_what_the_surface_says_gives_way_to_surface_sensing():
    core = _core(mwd_plausibility_rad_s=3.0)
    results = _run(core, 0.0, 6_000.0, Script(mwd=_steady(14.0), surface=_steady(8.0)))
    _on_surface_sensing(core, results, 8.0)
    counts = core.counters()["mwd_plausibility"]
    assert counts["failed"] == counts["checked"] > 20
    (since,) = [t for t, e in _events(results) if e.startswith("bit speed from surface")]
    # every period from the event on, the last included
    assert core.counters()["surface_sensing_s"] == pytest.approx((6_000.0 - since) * 1e-3)
    near = _core(mwd_plausibility_rad_s=3.0, mwd_bias_rad_s=0.0)
    kept = _run(near, 0.0, 6_000.0, Script(mwd=_steady(10.5), surface=_steady(8.0)))
    assert near.state == "active" and near.counters()["mwd_distrusted"] is None
    assert near.counters()["mwd_plausibility"]["failed"] == 0
    assert kept[-1][1].z_delayed == pytest.approx(10.5)  # the MWD, believed
    assert near.counters()["surface_sensing_s"] == 0.0
    off = _core(mwd_plausibility_rad_s=0.0)
    _run(off, 0.0, 6_000.0, Script(mwd=_steady(14.0), surface=_steady(8.0)))
    assert off.state == "active" and off.counters()["mwd_plausibility"] is None


def test_an_mwd_that_agrees_again_is_believed_again_and_says_so():
    core = _core(mwd_plausibility_rad_s=3.0)
    _run(core, 0.0, 6_000.0, Script(mwd=_steady(14.0), surface=_steady(8.0)))
    results = _run(core, 6_000.0, 12_000.0, Script(mwd=_steady(8.0), surface=_steady(8.0)))
    again = [(t, e) for t, e in _events(results) if e.startswith("bit speed from the MWD again")]
    assert len(again) == 1 and again[0][0] <= 8_500.0  # the 2 s window, and the reach
    assert kind_of(again[0][1]) == EventKind.STATE
    assert core.counters()["mwd_distrusted"] is None and core.state == "active"


def test_a_distrusted_mwd_with_the_surface_silent_ends_feedback_for_the_mwd():
    core = _core(mwd_plausibility_rad_s=3.0)
    _run(core, 0.0, 6_000.0, Script(mwd=_steady(14.0), surface=_steady(8.0)))
    results = _run(core, 6_000.0, 8_000.0, Script(mwd=_steady(14.0)))
    assert core.state == "fallback"
    assert all(_no_bit_speed(r) for t, r in results if t >= 7_000.0)
    # still distrusted: the MWD is not said to be back
    assert not [e for _, e in _events(results) if e.startswith("bit speed from the MWD")]
    assert core.counters()["mwd_distrusted"] == "mwd_implausible"


def test_surface_sensing_lost_and_found_while_the_mwd_stays_distrusted_is_said_again():
    """The observed bit implausible for half a second (feedback ends), then plausible
    again with the MWD still 6 rad/s off it: surface sensing again, said again.  (The
    string here is a sketch: its surface steps echo in the observer 2 tau later.)"""
    core = _core(mwd_plausibility_rad_s=3.0, bit_speed_max=20.0)
    off = Script(mwd=lambda t: 14.0 + 0.01 * ((t // 5) % 2))  # not one repeated value
    _run(core, 0.0, 6_000.0, Script(mwd=off.mwd, surface=_steady(8.0)))
    results = _run(core, 6_000.0, 6_500.0, Script(mwd=off.mwd, surface=_steady(40.0)))
    results += _run(core, 6_500.0, 6_700.0, Script(mwd=off.mwd, surface=_steady(8.0)))
    texts = [e for _, e in _events(results)]  # before the surface step's echo, 2 tau on
    assert texts[0].startswith("fallback to") and texts[0].endswith(CONTRADICTS)
    said = [e for e in texts if e.startswith("bit speed from")]
    assert said == [f"bit speed from surface sensing: {CONTRADICTS}"]
    assert core.state == "active" and core.counters()["mwd_distrusted"] == "mwd_implausible"


def test_a_distrusted_mwd_is_not_believed_again_across_a_gap_in_the_checks():
    """The same outage run on past the surface step's echo: the observer is not steady
    long enough for checks, the window's old checks expire, and the few new ones are no
    verdict; the last verdict stands, so the MWD, still 6 rad/s off, never steers again."""
    core = _core(mwd_plausibility_rad_s=3.0, bit_speed_max=20.0)
    off = Script(mwd=lambda t: 14.0 + 0.01 * ((t // 5) % 2))
    _run(core, 0.0, 6_000.0, Script(mwd=off.mwd, surface=_steady(8.0)))
    results = _run(core, 6_000.0, 6_500.0, Script(mwd=off.mwd, surface=_steady(40.0)))
    results += _run(core, 6_500.0, 12_000.0, Script(mwd=off.mwd, surface=_steady(8.0)))
    assert not [e for _, e in _events(results) if e.startswith("bit speed from the MWD")]
    assert core.counters()["mwd_distrusted"] == "mwd_implausible"
    settled = [r for t, r in results if t >= 7_500.0 and r.source == CommandSource.FEEDBACK]
    assert settled and all(abs(r.z_delayed - 8.0) < 1.0 for r in settled)  # the surface's


def test_a_distrusted_mwd_with_an_implausible_observer_ends_feedback_for_the_mwd():
    """Surface sensing is the fallback only where the observer's bit is plausible."""
    core = _core(mwd_plausibility_rad_s=3.0, bit_speed_max=20.0)
    results = _run(core, 0.0, 6_000.0, Script(mwd=_steady(14.0), surface=_steady(25.0)))
    assert core.state == "fallback" and core.state_reason == CONTRADICTS
    assert _no_bit_speed(results[-1][1])
    assert core.counters()["surface_sensing_s"] == 0.0


@pytest.mark.parametrize(
    ("mwd", "bias", "distrusted"),
    [(10.5, 1.0, True), (9.1, 1.0, True), (8.9, 1.0, False), (10.5, 2.6, False)],
    ids=["2.5-off", "1.1-off", "0.9-off", "within-a-wider-bias"],
)
def test_an_mwd_steadily_off_the_surface_on_average_is_distrusted(mwd, bias, distrusted):
    """A shadow stream, or a drifted tool: each sample within the 3 rad/s tolerance, but
    on average over 2 s beyond ``mwd_bias_rad_s`` off the observed bit: suspect."""
    core = _core(mwd_plausibility_rad_s=3.0, mwd_bias_rad_s=bias)
    results = _run(core, 0.0, 6_000.0, Script(mwd=_steady(mwd), surface=_steady(8.0)))
    assert core.counters()["mwd_plausibility"]["failed"] == 0
    if distrusted:
        _on_surface_sensing(core, results, 8.0)
    else:
        assert core.state == "active" and core.counters()["mwd_distrusted"] is None
    assert core.plausibility.mean_difference() == pytest.approx(mwd - 8.0, abs=0.05)


def test_an_observed_bit_speed_outside_the_plausible_range_ends_feedback():
    core = _core(sensing="surface", bit_speed_max=20.0)
    _run(core, 0.0, 2_000.0, Script(surface=_steady(12.0)))
    assert core.state == "active"
    results = _run(core, 2_000.0, 4_000.0, Script(surface=_steady(25.0)))
    assert core.state_reason == "the surface observer's bit speed is implausible"
    assert _no_bit_speed(results[-1][1])


# --- the fused observer's bias ----------------------------------------------------------------


def test_the_fused_bias_is_a_first_order_filter_on_the_mwd_residual():
    fusion = {"fusion_time_s": 4.0, "fusion_window_s": 0.5}
    core = _core(sensing="fused", law=fusion)
    mud_pulse = Script(mwd=_steady(8.3), surface=_steady(8.0), every=100)  # 2 Hz
    results, biases = [], []
    for second in range(10):
        results += _run(core, second * 1_000.0, (second + 1) * 1_000.0, mud_pulse)
        biases.append(core.bias)
    n = core.bias_samples
    assert n >= 15
    assert all(0.0 <= b <= c < 0.3 for b, c in itertools.pairwise(biases))  # never overshoots
    # the first sample weighs 1 - e^-1 (spacing = the time constant), then 0.5 s apart
    expected = 0.3 * (1.0 - math.exp(-1.0) * math.exp(-(n - 1) * 0.5 / 4.0))
    assert core.bias == pytest.approx(expected, rel=1e-3)
    assert results[-1][1].z_delayed == pytest.approx(8.0 + core.bias, abs=1e-3)
    counters = core.counters()
    assert counters["observer_bias"] == core.bias and counters["sensing"] == "fused"
    assert counters["fusion"] == {"samples": n, "outliers": 0}


def test_a_fused_residual_beyond_the_bias_limit_is_an_outlier():
    core = _core(sensing="fused", law={"fusion_window_s": 0.5, "fusion_max_bias_rad_s": 1.0})
    _run(core, 0.0, 5_000.0, Script(mwd=_steady(9.1), surface=_steady(8.0), every=100))
    fusion = core.counters()["fusion"]
    # 2 Hz samples taken from 0.48 s on, each fused once the observer covers +-0.5 s
    # around it (the bit seen tau late): those taken up to 5 s - tau - 0.5 s
    taken = [480.0 + 500.0 * k for k in range(10)]
    due = [t for t in taken if t + 500.0 <= 4_995.0 - TAU_MS]
    assert fusion == {"samples": 0, "outliers": len(due)}
    assert core.bias == 0.0


@pytest.mark.parametrize(("until_ms", "fused"), [(2_800.0, 0), (3_000.0, 1)])
def test_fused_samples_wait_until_the_observer_covers_their_window(until_ms, fused):
    core = _core(sensing="fused", law={"fusion_window_s": 2.0, "fusion_time_s": 1.0})
    _run(core, 0.0, until_ms, Script(mwd=_steady(8.3), surface=_steady(8.0), every=100))
    # the first sample, taken at 480 ms, needs the bit observed until 2480 ms: the surface
    # shows the bit tau later (at 2852 ms); the next one, at 980 ms, needs 3352 ms
    assert core.bias_samples == fused


# --- what the core reports --------------------------------------------------------------------


def test_the_counters_of_a_scripted_run():
    core = _core(mwd_plausibility_rad_s=0.0)
    results = _run(core, 0.0, 2_000.0, Script(mwd=_steady(), surface=_steady()))
    core.ingest(0, math.nan, 2_000 * MS)
    core.ingest(0, 5.0, 2_000 * MS, status=3)
    core.ingest(round(2_100 * MS), 5.0, 2_000 * MS)  # 100 ms in the future
    counters = core.counters()
    ticks = len(results)
    assert counters["accepted"] == ticks - 4  # every tick's sample, from 20 ms on
    assert counters["rejected"]["non_finite"] == 1
    assert counters["rejected"]["tool_fault"] == 1
    assert counters["rejected"]["future"] == 1
    assert counters["rejected_total"] == 3
    assert sum(counters["sources"].values()) == ticks
    engaged_at = next(i for i, (_, r) in enumerate(results) if r.source == CommandSource.FEEDBACK)
    assert counters["sources"]["feedback"] == ticks - engaged_at
    assert counters["sources"]["startup"] == engaged_at
    assert counters["latency_ms"]["count"] == ticks - 4
    assert counters["latency_ms"]["p50"] == pytest.approx(20.0, rel=0.05)
    assert counters["observer_bias"] is None and counters["sensing"] == "mwd"
    assert counters["fusion"] == {"samples": 0, "outliers": 0}
    assert counters["mwd_stuck"] is False and counters["implausible_surface"] == 0
    assert counters["non_finite_targets"] == 0


def test_a_duplicate_sample_is_refused_as_such():
    core = _core()
    assert core.ingest(10 * MS, 5.0, 30 * MS)
    assert not core.ingest(10 * MS, 5.0, 31 * MS)
    assert core.rejected["duplicate"] == 1 and core.accepted == 1


def test_stick_and_slip_are_events_once_each_tau_after_the_bit():
    core = _core(mwd_plausibility_rad_s=0.0)  # the surface here is a sketch, not a string's
    speeds = {0: 5.0, 1: 0.0, 2: 0.0, 3: 2.0}  # one a second

    def z(t):
        return speeds[min(int(t // 1_000), 3)]

    texts = [(t, e) for t, e in _events(_run(core, 0.0, 4_000.0, Script(mwd=z, surface=z)))]
    sticks = [t for t, e in texts if e == "stick detected" and kind_of(e) == EventKind.STICK]
    slips = [t for t, e in texts if e == "bit slipping again" and kind_of(e) == EventKind.STICK]
    # seen tau later, give or take the fit's half window (50 ms) and the 20 ms latency
    assert len(sticks) == 1 and abs(sticks[0] - (1_000.0 + TAU_MS)) <= 60.0
    assert len(slips) == 1 and abs(slips[0] - (3_000.0 + TAU_MS)) <= 60.0


def test_a_fused_sample_older_than_the_last_fused_one_moves_nothing():
    core = _core(sensing="fused", law={"fusion_time_s": 1.0, "fusion_window_s": 0.5})
    core.ingest(1_000 * MS, 8.3, 1_020 * MS)
    core.ingest(800 * MS, 8.6, 1_030 * MS)  # taken earlier, arrived later: no time between
    _run(core, 0.0, 3_000.0, Script(surface=_steady(8.0)))
    assert core.bias_samples == 2
    assert core.bias == pytest.approx(0.3 * (1.0 - math.exp(-1.0)), abs=1e-3)


def test_a_silent_surface_traces_no_bit_speed():
    core = _core(mode="product")
    results = _run(core, 0.0, 1_000.0, Script(mwd=_steady()))
    assert all(_no_bit_speed(r) for _, r in results)


# --- start-up, fallback speed and the well the core is given --------------------------------


@pytest.mark.parametrize(
    ("fallback", "initial"), [(-1.0, SETPOINT), (0.0, 0.0), (0.5, 0.5), (7.0, 7.0)]
)
def test_before_any_measurement_the_drive_is_held_at_the_fallback_speed(fallback, initial):
    core = _core(fallback_speed=fallback)
    assert core.command == initial
    (_, first), *_ = _run(core, 0.0, 5.0, Script())
    assert first.command == initial and first.source == CommandSource.STARTUP


def test_a_given_initial_speed_wins_over_the_fallback_speed():
    assert _core(fallback_speed=7.0, initial=3.0).command == 3.0


@pytest.mark.parametrize("fallback", [0.0, 0.5])
def test_a_configured_fallback_speed_is_used_down_to_zero(fallback):
    core = _core(fallback_speed=fallback)
    _run(core, 0.0, 1_000.0, Script(mwd=_steady(), surface=_steady()))
    said = _events(_run(core, 1_000.0, 2_000.0, Script(surface=_steady())))
    assert any(e.startswith(f"fallback to {fallback:g} rad/s:") for _, e in said)
    assert core.command == fallback


OTHER_WELL = WELL.with_changes(top_damping_n_m_s=1500.0, weight_on_bit_n=60_000.0)


def _rigid_speed(well, z):
    return z + float(sliding_bit_torque(well, z)) / well.top_damping_n_m_s


def test_the_law_is_tuned_for_the_well_the_core_is_given():
    core = _core(mode="product", well=OTHER_WELL)
    core.apply(OperatorAction(engage=False))  # hand back: the law's steady-state speed
    assert core.disengaged_target == pytest.approx(_rigid_speed(OTHER_WELL, SETPOINT), rel=1e-9)


def test_a_law_switch_keeps_the_well_the_core_was_given():
    core = _core(mode="paper", well=OTHER_WELL, operator=OperatorSettings(laws=["product"]))
    core.apply(OperatorAction(law="product"))
    core.apply(OperatorAction(engage=False))
    assert core.disengaged_target == pytest.approx(_rigid_speed(OTHER_WELL, SETPOINT), rel=1e-9)


@pytest.mark.parametrize("mode", ["paper_pi"])
def test_a_law_that_holds_the_drive_hands_back_at_the_speed_it_holds(mode):
    core = _core(mode=mode)
    core.set_initial_speed(6.0)
    core.apply(OperatorAction(engage=False))
    assert core.disengaged_target == 6.0
    core.apply(OperatorAction(engage=True))
    _surface(core, 0.0, 7.0)  # the drive measured at 7 + T / c_a before feedback
    core.apply(OperatorAction(engage=False))
    assert core.disengaged_target == pytest.approx(_rigid_speed(WELL, 7.0), rel=1e-12)


def test_a_switched_law_holds_the_drive_where_it_is():
    core = _core(mode="paper", operator=OperatorSettings(laws=["paper_pi"]), initial=4.0)
    core.apply(OperatorAction(law="paper_pi"))
    core.apply(OperatorAction(engage=False))
    assert core.disengaged_target == 4.0


# --- what the delay line keeps --------------------------------------------------------------


@pytest.mark.parametrize(
    ("sensing", "age_s", "kept"),
    [
        ("mwd", 1.70, True),  # 2 tau + 1 s = 1.74 s
        ("mwd", 1.80, False),
        ("fused", 30.0, True),  # mud pulse: the MWD only corrects the observer
        ("fused", 41.0, False),
    ],
)
def test_how_old_a_sample_may_be(sensing, age_s, kept):
    core = _core(sensing=sensing)
    arrival = 100 * 1_000 * MS
    assert core.ingest(arrival - round(age_s * 1e9), 10.0, arrival) is kept
    assert core.rejected["too_old"] == (0 if kept else 1)


def test_plausibility_checks_run_for_any_positive_tolerance_and_a_slow_link():
    core = _core(mwd_plausibility_rad_s=0.5)
    # a sample 1.7 s late needs the observed bit from 1.7 - tau + 0.25 s back: 1.58 s
    _run(core, 0.0, 6_000.0, Script(mwd=_steady(8.0), surface=_steady(8.0), latency_ms=1_700.0))
    assert core.counters()["mwd_plausibility"]["checked"] > 20


def test_the_surface_observer_smooths_with_the_configured_time():
    core = _core(sensing="surface", law={"observer_smoothing_s": 0.2})
    assert core.observer is not None and core.observer.smoothing_ns == 0.2e9


# --- periods, instants, re-engagement -------------------------------------------------------


def test_the_setpoint_ramp_counts_the_time_between_ticks_not_the_ticks():
    core = _core(operator=OperatorSettings(setpoint_rate_rad_s2=0.5))
    core.apply(OperatorAction(setpoint=12.0))
    for k in range(101):  # ticks 10 ms apart for 1 s
        core.tick(k * 10 * MS)
    # the first tick counts one period (5 ms), then 100 gaps of 10 ms
    assert core.setpoint == pytest.approx(SETPOINT + 0.5 * (0.005 + 1.0), abs=1e-9)


def test_each_result_says_its_instant_and_the_bit_instant_it_used():
    core = _core()
    results = _run(core, 0.0, 1_000.0, Script(mwd=_steady(), surface=_steady()))
    t, last = results[-1]
    assert last.t_ns == round(t * MS)
    lead_ns = round(0.5 * PERIOD_MS * MS)  # the actuator's hold: half a period
    assert last.z_t_ns == round(t * MS) - round(WELL.constants().tau * 1e9) + lead_ns
    observed = _core(sensing="surface")
    results = _run(observed, 0.0, 2_000.0, Script(surface=_steady()))
    t, last = results[-1]
    # the observer has seen the bit up to tau before the newest surface sample, less its lag
    newest = observed.observer.newest_ns
    assert last.z_t_ns == newest < round(t * MS) - round(WELL.constants().tau * 1e9)


@pytest.mark.parametrize("away", ["hand_back", "standby"])
def test_coming_back_engages_feedback_again_bumplessly(away):
    core = _core()
    live = Script(mwd=_steady(), surface=_steady())
    _run(core, 0.0, 1_000.0, live)
    if away == "hand_back":
        core.apply(OperatorAction(engage=False))
    else:
        core.standby = True
    _run(core, 1_000.0, 1_500.0, live)
    held = core.command
    if away == "hand_back":
        core.apply(OperatorAction(engage=True))
    else:
        core.standby = False
    (_, back), *_ = _run(core, 1_500.0, 1_505.0, live)
    assert any(e in back.events for e in ("feedback engaged", "feedback recovered"))
    if away == "hand_back":  # handed back at the paper law's Omega0, its own command here
        assert back.command == pytest.approx(held, abs=1e-9)


def test_a_gap_outlasting_the_stale_timeout_ends_feedback_as_stale():
    # samples 600 ms apart: z(t - tau) falls between two of them (a gap, held), and
    # nothing is accepted for longer than the 0.1 s timeout
    core = _core(stale_timeout_s=0.1)
    _run(core, 0.0, 1_000.0, Script(mwd=_steady(), surface=_steady()))
    slow = _run(core, 1_000.0, 4_000.0, Script(mwd=_steady(), surface=_steady(), every=120))
    said = [e for _, e in _events(slow)]
    assert said[0] == "fallback to 10 rad/s: stale data, nothing accepted for 0.1 s"


def test_back_from_standby_without_a_bit_speed_says_why():
    core = _core()
    _run(core, 0.0, 1_000.0, Script(mwd=_steady(), surface=_steady()))
    core.standby = True
    _run(core, 1_000.0, 1_600.0, Script(surface=_steady()))  # past t - tau's last sample
    core.standby = False
    said = [e for _, e in _events(_run(core, 1_600.0, 1_700.0, Script(surface=_steady())))]
    assert "state: standby -> engaging (waiting for a usable bit speed)" in said


def test_back_from_standby_after_a_fallback_stays_in_fallback_and_says_so():
    core = _core()
    _run(core, 0.0, 1_000.0, Script(mwd=_steady(), surface=_steady()))
    _run(core, 1_000.0, 2_000.0, Script(surface=_steady()))  # falls back
    core.standby = True
    _run(core, 2_000.0, 2_100.0, Script(surface=_steady()))
    core.standby = False
    said = [e for _, e in _events(_run(core, 2_100.0, 2_200.0, Script(surface=_steady())))]
    assert "state: standby -> fallback (feedback lost)" in said


def test_a_fresh_core_is_engaging_because_it_is_starting():
    core = _core()
    assert (core.state, core.state_reason) == ("engaging", "starting")


def test_a_law_that_holds_the_drive_starts_holding_the_initial_command():
    core = _core(mode="paper_pi", initial=4.0)
    core.apply(OperatorAction(engage=False))
    assert core.disengaged_target == 4.0


def test_a_law_on_surface_signals_alone_traces_no_bit_speed():
    core = _core(mode="softtorque")
    results = _run(core, 0.0, 500.0, Script(surface=_steady()))
    assert results[-1][1].source == CommandSource.FEEDBACK
    assert _no_bit_speed(results[-1][1])


def test_a_new_core_stands_by_for_nothing_distrusts_nothing_and_has_reported_nothing():
    core = _core()
    assert core.standby is False and core.startup_reported is False
    assert core.distrusted == "" and core.counters()["mwd_distrusted"] is None


def test_the_samples_waiting_to_be_fused_are_at_most_ten_thousand():
    core = _core(sensing="fused")
    for k in range(10_001):  # no surface yet: the observer covers none of them
        assert core.ingest(k * 5 * MS, 8.0, k * 5 * MS + 20 * MS)
    assert len(core._to_fuse) == 10_000 and core._to_fuse[0] == (5 * MS, 8.0)


def _fused_against(observed, mwd: float, until_ms: float = 20_000.0) -> ControllerCore:
    """A fused core whose observer saw ``observed(t_ms)`` every 10 ms up to ``until_ms``,
    given one MWD sample of ``mwd`` taken at 10 s."""
    core = _core(sensing="fused")
    for t in range(0, round(until_ms) + 1, 10):
        core.observer.line.push(t * MS, observed(t))
    core.ingest(10_000 * MS, mwd, 10_020 * MS)
    return core


def test_fusion_judges_the_observed_range_against_the_mwd_samples_own_speed():
    """Observed 10 rad/s give or take 0.19 (steady to within 2 % of 10, not of 5): an MWD
    sample of 5 rad/s is not set against it, so it is no outlier either."""
    core = _fused_against(lambda t: (10.0, 10.19)[(t // 10) % 2], 5.0)
    assert core.fusion_outliers == 0 and core.bias_samples == 0


def test_a_residual_of_exactly_the_largest_bias_is_fused():
    core = _fused_against(lambda t: 8.0, 9.0)  # fusion_max_bias_rad_s = 1.0
    assert core.bias_samples == 1 and core.fusion_outliers == 0
    assert core.bias == pytest.approx(1.0 - math.exp(-1.0))  # one time constant's spacing


def test_a_sample_is_fused_as_soon_as_the_observer_reaches_its_window_end():
    core = _fused_against(lambda t: 8.0, 8.5, until_ms=15_000.0)  # 10 s + fusion_window_s
    assert core.bias_samples == 1


def test_the_ramp_lands_on_the_request_itself_on_its_last_step():
    """10 + (0.6 - 10) is not 0.6 in floating point: the last step is the request."""
    core = _core(operator=OperatorSettings(setpoint_rate_rad_s2=1.0))
    core.setpoint_target = 0.6
    core._ramp_setpoint(abs(0.6 - SETPOINT))  # exactly the gap's worth of ramp
    assert core.setpoint == 0.6


def test_the_slow_start_is_reported_at_exactly_five_seconds():
    core = _core()
    core.startup_s = 4.0
    events: list[str] = []
    core._report_slow_start(core._law_inputs(0)[0], 1.0, events)
    assert core.startup_s == 5.0 and core.startup_reported and len(events) == 1


def test_engaged_and_disengaged_are_booleans_through_every_change_of_hands():
    """The status publishes them as JSON: false, never null."""
    core = _core(operator=OperatorSettings(laws=["product"]))
    live = Script(mwd=_steady(), surface=_steady())
    _run(core, 0.0, 1_000.0, live)
    assert core.engaged is True
    core.apply(OperatorAction(law="product"))
    assert core.engaged is False  # until the next period starts the new law
    core.apply(OperatorAction(engage=False))
    _run(core, 1_000.0, 1_100.0, live)
    assert core.disengaged is True and core.engaged is False
    core.apply(OperatorAction(engage=True))
    assert core.disengaged is False
    core.standby = True
    _run(core, 1_100.0, 1_200.0, live)
    assert core.engaged is False


@pytest.mark.parametrize("tau", [TAU_MS * 1e-3, 1.5], ids=["paper", "a-4-km-string"])
def test_the_plausibility_observer_is_the_laws_observer_with_the_checks_horizon(tau):
    """Its smoothing is the law's; its horizon 2 tau + 1 s and the quarter second reach,
    on a short string as on a long one."""
    core = _core(law={"observer_smoothing_s": 0.2, "tau": tau})
    observer = core.plausibility.observer
    assert observer.smoothing_ns == pytest.approx(0.2e9)
    assert observer.line.horizon_ns == int((2.0 * tau + 1.0 + 0.25) * 1e9)
