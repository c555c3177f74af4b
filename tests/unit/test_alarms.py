"""Alarms as ISA-18.2 has them: one per condition, on- and off-delays against chattering,
the four states and their acknowledgement, each change said once."""

from __future__ import annotations

import pytest

from controller.alarms import ALARMS, AlarmSettings, AlarmTable


def _table(on=1.0, off=3.0):
    return AlarmTable(AlarmSettings(on_delay_s=on, off_delay_s=off))


def _run(table, holding_at, t0, t1, dt=0.1):
    """Update every ``dt`` from t0 to t1 with the conditions ``holding_at(t)``."""
    events = []
    n = round((t1 - t0) / dt)
    for k in range(n + 1):
        t = round(t0 + k * dt, 9)
        events += [(t, e) for e in table.update(t, holding_at(t))]
    return events


def test_a_condition_shorter_than_the_on_delay_raises_nothing():
    table = _table(on=1.0)
    events = _run(table, lambda t: {"mwd_link"} if 2.0 <= t < 2.9 else set(), 0.0, 10.0)
    assert events == []
    assert table.alarms["mwd_link"].state == "normal"


def test_raised_after_the_on_delay_cleared_after_the_off_delay_then_acknowledged():
    table = _table(on=1.0, off=3.0)
    events = _run(table, lambda t: {"feedback_lost"} if 2.0 <= t < 6.0 else set(), 0.0, 12.0)
    # held from 2.0: raised at 3.0; gone from 6.0: cleared at 9.0
    assert events == [
        (3.0, "alarm raised: feedback_lost (severity 800): " + ALARMS["feedback_lost"].message),
        (9.0, "alarm cleared: feedback_lost"),
    ]
    alarm = table.alarms["feedback_lost"]
    assert (alarm.state, alarm.raised_s, alarm.cleared_s) == ("returned", 3.0, 9.0)
    assert table.shown()[0]["name"] == "feedback_lost"  # returned, unacknowledged: still shown
    assert table.acknowledge(12.0, "feedback_lost", "driller") == [
        "alarm acknowledged: feedback_lost by driller"
    ]
    assert alarm.state == "normal" and table.shown() == []


def test_acknowledged_while_active_goes_to_normal_when_it_clears():
    table = _table(on=0.0, off=0.0)
    table.update(0.0, {"stick_slip"})
    assert table.alarms["stick_slip"].state == "unacknowledged"
    table.acknowledge(1.0, "all", "web:driller")
    alarm = table.alarms["stick_slip"]
    assert (alarm.state, alarm.acknowledged_by) == ("acknowledged", "web:driller")
    assert table.active_count == 1 and table.unacknowledged_count == 0
    assert table.update(2.0, set()) == ["alarm cleared: stick_slip"]
    assert alarm.state == "normal"


def test_a_chattering_condition_makes_one_alarm_not_a_flood():
    table = _table(on=1.0, off=3.0)
    # 0.6 s on, 0.6 s off for a minute: one raise, no clear while it chatters
    chatter = {"stick_slip"}
    events = _run(table, lambda t: chatter if (t % 1.2) < 0.6 else set(), 0.0, 60.0, 0.05)
    assert events == []  # never held a whole second
    events = _run(table, lambda t: chatter if (t % 2.4) < 1.6 else set(), 60.0, 120.0, 0.05)
    texts = [e for _, e in events]
    assert texts == [texts[0]] and texts[0].startswith("alarm raised: stick_slip")
    assert table.alarms["stick_slip"].raised_count == 1


def test_raised_again_after_it_returned_to_normal_counts_twice():
    table = _table(on=0.0, off=0.0)
    for t, holding in ((0.0, {"fault"}), (1.0, set()), (2.0, {"fault"})):
        table.update(t, holding)
    alarm = table.alarms["fault"]
    assert alarm.raised_count == 2 and alarm.state == "unacknowledged" and alarm.cleared_s is None


def test_the_list_is_highest_severity_first_and_acknowledging_nothing_says_so():
    table = _table(on=0.0)
    table.update(0.0, {"tool_clock"})
    table.update(1.0, {"tool_clock", "fault"})
    assert [a["name"] for a in table.shown()] == ["fault", "tool_clock"]
    assert [a["severity"] for a in table.shown()] == [900, 300]
    assert table.acknowledge(2.0, "mwd_link", "x") == [
        "operator: acknowledge mwd_link: nothing to acknowledge"
    ]
    assert "no such alarm" in table.acknowledge(2.0, "boom", "x")[0]
    with pytest.raises(KeyError):
        table.update(3.0, {"boom"})
