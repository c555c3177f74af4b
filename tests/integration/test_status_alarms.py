"""The status and the alarms through the real runtime and plant (in-process loop): the
demo's stick at engagement raises stick_slip once; an MWD outage raises feedback_lost and
mwd_link once each, after their on-delay, and clears them after the off-delay once the
link is back; a live action takes effect on the next control period."""

from __future__ import annotations

import pytest

from controller.alarms import ALARMS
from controller.operator import OperatorAction
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import load_scenario

OUTAGE = (22.0, 28.0)  # s: the MWD link drops everything


def _silence(t_ns, mwd):
    if OUTAGE[0] <= t_ns * 1e-9 < OUTAGE[1]:
        while mwd.recv(0.0) is not None:
            pass


@pytest.fixture(scope="module")
def outage():
    return run_virtual(load_scenario("demo"), "can", {"scenario": {"duration_s": 42.0}}, _silence)


def _alarm_events(run):
    return [(t, e) for t, e in run.events if e.startswith("alarm")]


def test_an_outage_raises_each_alarm_once_and_clears_it(outage):
    events = _alarm_events(outage)
    raised = {e.split(":")[1].split()[0]: t for t, e in events if e.startswith("alarm raised")}
    cleared = {e.split(": ")[1]: t for t, e in events if e.startswith("alarm cleared")}
    assert set(raised) >= {"feedback_lost", "mwd_link"}
    assert len([e for _, e in events if "raised: feedback_lost" in e]) == 1
    # the stale timeout (0.5 s, default) then the on-delay (1 s), at a status period (0.1 s)
    stale, on, off, period = 0.5, 1.0, 3.0, 0.1
    assert OUTAGE[0] + stale + on <= raised["mwd_link"] <= OUTAGE[0] + stale + on + 2 * period
    # back at 26 s: the link is fresh at once, the alarm clears after the off-delay
    assert OUTAGE[1] + off <= cleared["mwd_link"] <= OUTAGE[1] + off + 2 * period
    assert cleared["feedback_lost"] >= OUTAGE[1] + off
    # the bit sticks at engagement (0.5 to 3.4 s, the demo's own figure): once, cleared
    # when the stuck samples have left the 10 s window and the off-delay has passed
    assert len([e for _, e in events if "raised: stick_slip" in e]) == 1
    assert 3.4 + 10.0 + off <= cleared["stick_slip"] <= 3.4 + 10.0 + off + 0.5


def test_the_status_shows_the_outage_and_the_recovery(outage):
    at = {round(s["t_s"], 1): s for s in outage.statuses}
    before, during, after = at[20.0], at[26.0], at[41.0]
    assert before["state"] == "active" and before["bit_speed_source"] == "mwd"
    assert before["mwd_age_s"] < 0.1 and before["alarms_active"] == 0
    assert before["ssi"] < 0.05 and before["stick_fraction"] == 0.0
    assert during["state"] == "fallback" and during["command_source"] == "fallback"
    assert during["mwd_age_s"] == pytest.approx(26.0 - OUTAGE[0], abs=0.1)
    names = {a["name"]: a for a in during["alarms"]}
    assert names["feedback_lost"]["state"] == "unacknowledged" and names["feedback_lost"]["active"]
    assert after["state"] == "active"
    # cleared but never acknowledged: still on the list, as returned
    assert {a["name"]: a["state"] for a in after["alarms"]}["mwd_link"] == "returned"
    assert after["alarms_active"] == 0 and after["alarms_unacknowledged"] >= 2


def test_a_live_action_is_taken_on_the_next_period():
    def driller(t_ns, inbox):
        if t_ns == 15 * 10**9:
            inbox.submit(OperatorAction(setpoint=6.0), "opcua")
            inbox.submit(OperatorAction(setpoint=1000.0), "opcua")
            inbox.submit(OperatorAction(acknowledge="all"), "web:driller")

    run = run_virtual(
        load_scenario("demo"), "can", {"scenario": {"duration_s": 20.0}}, operator=driller
    )
    said = [(t, e) for t, e in run.events if e.startswith(("operator", "alarm"))]
    refusal = "setpoint 1000.0 outside [0.5, 100] rad/s"
    assert [e for _, e in said] == [
        "alarm raised: stick_slip (severity 700): " + ALARMS["stick_slip"].message,
        "operator (opcua): setpoint 6 rad/s",
        f"operator (opcua): refused setpoint 1000 rad/s: {refusal}",
        "alarm acknowledged: stick_slip by web:driller",
        "alarm cleared: stick_slip",  # acknowledged before it cleared: normal, off the list
    ]
    assert said[0][0] < 15.0 and [round(t, 6) for t, _ in said[1:4]] == [15.0] * 3
    assert said[4][0] > 15.0
    last = run.statuses[-1]
    assert last["setpoint_request"] == 6.0 and last["alarms"] == []
    assert (last["operator"]["taken"], last["operator"]["refused"]) == (2, 1)
    # the request ramps at operator.setpoint_rate_rad_s2 = 0.5: 8 -> 6 in 4 s
    ramp = {round(s["t_s"], 1): s["setpoint_applied"] for s in run.statuses}
    assert ramp[17.0] == pytest.approx(7.0, abs=0.01) and ramp[19.5] == pytest.approx(6.0)


def test_a_request_below_the_floor_raises_the_advisory_and_the_status_shows_the_floor():
    # the paper's well: floor 2.90 rad/s; the driller asks 2.5 at 10 s (below it)
    def driller(t_ns, inbox):
        if t_ns == 10 * 10**9:
            inbox.submit(OperatorAction(setpoint=2.5), "opcua")

    run = run_virtual(
        load_scenario("demo"), "can", {"scenario": {"duration_s": 16.0}}, operator=driller
    )
    before = [s for s in run.statuses if s["t_s"] < 10.0]
    assert all(s["stick_slip_floor_rad_s"] == pytest.approx(2.905, abs=0.05) for s in before[-5:])
    assert before[-1]["max_wob_for_request_n"] > run.statuses[-1]["max_wob_for_request_n"]
    raised = [t for t, e in run.events if e.startswith("alarm raised: below_floor")]
    assert len(raised) == 1 and 10.0 < raised[0] < 12.5  # on its 1 s on-delay
    assert any(a["name"] == "below_floor" for a in run.statuses[-1]["alarms"])
