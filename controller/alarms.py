"""Alarms a driller acts on, in the spirit of ISA-18.2: one alarm per condition, raised
after the condition has held ``on_delay_s`` and cleared after it has been gone
``off_delay_s`` (a chattering condition makes one alarm, not a flood), each with its
severity, the time it was raised and cleared, and an acknowledgement.

An alarm's state is one of ISA-18.2's four: ``normal`` (inactive, acknowledged),
``unacknowledged`` (active, not yet acknowledged), ``acknowledged`` (active,
acknowledged) and ``returned`` (inactive, not yet acknowledged: it stays on the list until
acknowledged).  Severities follow OPC UA's 1-1000 scale.

``[alarms]`` in the controller config: ``ssi_high`` and ``stick_fraction_high`` (the
stick-slip severity and the stuck share over the status window that raise
``stick_slip``), ``on_delay_s``, ``off_delay_s``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rigkit.settings import Settings, setting

RAISED = "alarm raised: "  # the event's prefix; the alarm's name follows

NORMAL, UNACKNOWLEDGED, ACKNOWLEDGED, RETURNED = (
    "normal",
    "unacknowledged",
    "acknowledged",
    "returned",
)

# condition: (severity 1-1000, what the driller reads)
CONDITIONS: dict[str, tuple[int, str]] = {
    "fault": (900, "controller fault, latched until restart: the drive at the fallback speed"),
    "bit_stalled": (800, "the bit has not turned for a whole status window while engaged"),
    "feedback_lost": (800, "bit-speed feedback lost: the drive at the fallback speed"),
    "stick_slip": (700, "stick-slip: severity or stuck share above the alarm limit"),
    "other_writer": (600, "another writer holds the top drive: our commands are refused"),
    "mwd_link": (500, "MWD link silent: no bit-speed sample within the stale timeout"),
    "surface_link": (500, "surface signals silent: no top-drive speed or torque"),
    "tool_clock": (300, "the downhole tool's clock is not yet known: samples wait"),
}


@dataclass(frozen=True)
class AlarmSettings(Settings):
    SECTION = "alarms"

    ssi_high: float = setting(
        0.5, gt=0.0, le=10.0, help="stick-slip severity that raises stick_slip"
    )
    stick_fraction_high: float = setting(
        0.01, gt=0.0, le=1.0, help="stuck share of the window that raises stick_slip"
    )
    on_delay_s: float = setting(
        1.0, unit="s", ge=0.0, le=600.0, help="a condition must hold this long to raise its alarm"
    )
    off_delay_s: float = setting(
        3.0, unit="s", ge=0.0, le=600.0, help="and be gone this long to clear it"
    )


@dataclass
class Alarm:
    name: str
    severity: int
    message: str
    state: str = NORMAL
    raised_s: float | None = None
    cleared_s: float | None = None
    acknowledged_s: float | None = None
    acknowledged_by: str | None = None
    raised_count: int = 0
    _since_s: float | None = field(default=None, repr=False)  # condition changed at

    @property
    def active(self) -> bool:
        return self.state in (UNACKNOWLEDGED, ACKNOWLEDGED)

    @property
    def shown(self) -> bool:
        """On the driller's list: active, or returned and not yet acknowledged."""
        return self.state != NORMAL

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "severity": self.severity,
            "message": self.message,
            "state": self.state,
            "active": self.active,
            "acknowledged": self.state in (NORMAL, ACKNOWLEDGED),
            "raised_s": self.raised_s,
            "cleared_s": self.cleared_s,
            "acknowledged_s": self.acknowledged_s,
            "acknowledged_by": self.acknowledged_by,
            "raised_count": self.raised_count,
        }


class AlarmTable:
    """Every condition's alarm; :meth:`update` once a status period with the conditions
    that hold, :meth:`acknowledge` from the driller.  Both return events for the trace."""

    def __init__(self, settings: AlarmSettings):
        self.settings = settings
        self.alarms = {
            name: Alarm(name, severity, message) for name, (severity, message) in CONDITIONS.items()
        }

    def update(self, t_s: float, holding: set[str]) -> list[str]:
        unknown = holding - self.alarms.keys()
        if unknown:
            raise KeyError(f"unknown alarm conditions {sorted(unknown)}")
        events = []
        for alarm in self.alarms.values():
            wanted = alarm.name in holding
            if wanted == alarm.active:
                alarm._since_s = None
                continue
            if alarm._since_s is None:
                alarm._since_s = t_s
            delay = self.settings.on_delay_s if wanted else self.settings.off_delay_s
            if t_s - alarm._since_s + 1e-9 < delay:
                continue
            alarm._since_s = None
            if wanted:
                alarm.state = UNACKNOWLEDGED
                alarm.raised_s, alarm.cleared_s = t_s, None
                alarm.acknowledged_s = alarm.acknowledged_by = None
                alarm.raised_count += 1
                events.append(f"{RAISED}{alarm.name} (severity {alarm.severity}): {alarm.message}")
            else:
                alarm.cleared_s = t_s
                alarm.state = NORMAL if alarm.state == ACKNOWLEDGED else RETURNED
                events.append(f"alarm cleared: {alarm.name}")
        return events

    def acknowledge(self, t_s: float, name: str, by: str) -> list[str]:
        """Acknowledge one alarm by name, or every shown one with ``all``."""
        if name != "all" and name not in self.alarms:
            return [f"operator: refused acknowledge {name!r}: no such alarm"]
        chosen = self.alarms.values() if name == "all" else [self.alarms[name]]
        events = []
        for alarm in chosen:
            if alarm.state not in (UNACKNOWLEDGED, RETURNED):
                continue
            alarm.state = ACKNOWLEDGED if alarm.state == UNACKNOWLEDGED else NORMAL
            alarm.acknowledged_s, alarm.acknowledged_by = t_s, by
            events.append(f"alarm acknowledged: {alarm.name} by {by}")
        return events or [f"operator: acknowledge {name}: nothing to acknowledge"]

    def shown(self) -> list[dict[str, object]]:
        """The driller's list: highest severity first, then the newest."""
        alarms = [a for a in self.alarms.values() if a.shown]
        alarms.sort(key=lambda a: (-a.severity, -(a.raised_s or 0.0)))
        return [a.as_dict() for a in alarms]

    @property
    def active_count(self) -> int:
        return sum(a.active for a in self.alarms.values())

    @property
    def unacknowledged_count(self) -> int:
        return sum(a.state in (UNACKNOWLEDGED, RETURNED) for a in self.alarms.values())
