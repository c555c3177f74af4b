"""The web HMI's sessions and login hold-back, on a clock of the test's own, against
ASVS-style rules worked out by hand: idle and absolute expiry, a per-user cap that never
touches another user, FAILURES wrong passwords within WINDOW_S holding a name back for
HOLD_S."""

from __future__ import annotations

import pytest

from controller.hmi.sessions import (
    ABSOLUTE_S,
    FAILURES,
    HOLD_S,
    IDLE_S,
    NAMES,
    PER_USER,
    WINDOW_S,
    Sessions,
)
from controller.hmi.users import User

DRILLER, VIEWER = User("driller", "operator"), User("visitor", "viewer")


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock():
    return Clock()


def test_a_session_lives_while_used_and_ends_idle_or_at_its_shift(clock):
    sessions = Sessions(clock)
    token, start = sessions.open(DRILLER), clock.t
    clock.t += IDLE_S  # exactly the idle limit: still alive, and kept alive
    assert sessions.user(token) == DRILLER
    while clock.t - start + IDLE_S / 2 <= ABSOLUTE_S:
        clock.t += IDLE_S / 2
        assert sessions.user(token) == DRILLER
    clock.t += IDLE_S / 2
    assert sessions.user(token) is None  # past the absolute limit, however busy
    idle = sessions.open(DRILLER)
    clock.t += IDLE_S + 0.001
    assert sessions.user(idle) is None and len(sessions) == 0  # both ended, neither kept


def test_a_user_holds_at_most_per_user_sessions_and_never_ends_anothers(clock):
    sessions = Sessions(clock)
    driller = sessions.open(DRILLER)
    viewers = [sessions.open(VIEWER) for _ in range(10 * PER_USER)]
    assert sessions.user(driller) == DRILLER
    alive = [t for t in viewers if sessions.user(t) == VIEWER]
    assert alive == viewers[-PER_USER:]  # the newest, the oldest ended first
    sessions.close(driller)
    assert sessions.user(driller) is None and sessions.user("no such token") is None


def test_wrong_passwords_hold_the_name_back_and_a_right_one_clears_them(clock):
    sessions = Sessions(clock)
    for _ in range(FAILURES - 1):
        sessions.failed("driller")
    assert sessions.held_for("driller") == 0.0
    sessions.open(DRILLER)  # the right password: the count starts again
    for _ in range(FAILURES - 1):
        sessions.failed("driller")
    assert sessions.held_for("driller") == 0.0
    sessions.failed("driller")
    assert sessions.held_for("driller") == HOLD_S and sessions.held_for("visitor") == 0.0
    clock.t += HOLD_S / 2
    assert sessions.held_for("driller") == HOLD_S / 2
    clock.t += HOLD_S / 2
    assert sessions.held_for("driller") == 0.0


def test_failures_spread_wider_than_the_window_hold_nothing(clock):
    sessions = Sessions(clock)
    for _ in range(3 * FAILURES):
        sessions.failed("driller")
        clock.t += WINDOW_S / (FAILURES - 1) + 0.01
    assert sessions.held_for("driller") == 0.0


def test_the_failures_of_at_most_names_names_are_remembered(clock):
    sessions = Sessions(clock)
    for _ in range(FAILURES - 1):
        sessions.failed("driller")
    for k in range(NAMES):
        sessions.failed(f"guess{k}")
    sessions.failed("driller")  # its earlier failures were forgotten, the oldest name
    assert sessions.held_for("driller") == 0.0
    assert len(sessions._failures) == NAMES
