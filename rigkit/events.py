"""What a service says happened: an event is its text, with a kind.

An :class:`Event` reads as its text everywhere a string does (logs, the trace, the
driller's last-event line), and carries its :class:`EventKind`, so that what counts or
sorts events (refused operator actions, raised alarms, the log level) reads the kind,
never the wording.  The trace files each event under ``<service>/events/<kind>``.
"""

from __future__ import annotations

import enum
from typing import Any


class EventKind(enum.StrEnum):
    INFO = "info"
    STATE = "state"  # a change of the controller's state
    FALLBACK = "fallback"  # feedback lost: the drive at the fallback speed
    STICK = "stick"  # the bit sticks, or slips again
    GUARD = "guard"  # a law's guard overrides its feedback (break-away, stall)
    OPERATOR = "operator"  # an operator action taken
    REFUSED = "refused"  # an operator action or a command refused
    REFUSED_INPUTS = "refused_inputs"  # measurements refused, counted by reason
    WRITER = "writer"  # who holds the top drive changed
    ALARM_RAISED = "alarm_raised"
    ALARM_CLEARED = "alarm_cleared"
    ALARM_ACKNOWLEDGED = "alarm_acknowledged"
    CLOCK = "clock"  # the tool's clock: known, stepped

    @property
    def level(self) -> str:
        """The log and trace level a driller's eye should meet it at."""
        return "WARN" if self in _WARNINGS else "INFO"


_WARNINGS = {
    EventKind.FALLBACK,
    EventKind.STICK,
    EventKind.GUARD,
    EventKind.REFUSED,
    EventKind.REFUSED_INPUTS,
    EventKind.WRITER,
    EventKind.ALARM_RAISED,
}


class Event(str):
    """An event's text, its ``kind`` and its ``subject`` (the alarm, the user, ...)."""

    kind: EventKind
    subject: str

    def __new__(cls, text: str, kind: EventKind = EventKind.INFO, subject: str = "") -> Event:
        event = super().__new__(cls, text)
        event.kind = kind
        event.subject = subject
        return event

    def reworded(self, text: str) -> Event:
        """The same event, said otherwise (e.g. naming the interface it came through)."""
        return Event(text, self.kind, self.subject)

    def __reduce__(self) -> tuple[Any, ...]:
        return (Event, (str(self), self.kind, self.subject))


def kind_of(event: str) -> EventKind:
    """The kind of an event (a plain string is ``info``)."""
    return event.kind if isinstance(event, Event) else EventKind.INFO


class DecadeReport:
    """When a growing count is worth saying: the first time it reaches 1, 10, 100, ...
    (a count that jumps past one is said once, at the jump): every kind of trouble is
    heard, and a flood of it makes a handful of lines, not a flood."""

    def __init__(self) -> None:
        self._next = 1

    def due(self, count: int) -> bool:
        if count < self._next:
            return False
        self._next = 10 ** len(str(count))
        return True
