"""Alarms a driller acts on, in the spirit of ISA-18.2: one alarm per condition, raised
after the condition has held ``on_delay_s`` and cleared after it has been gone
``off_delay_s`` (a chattering condition makes one alarm, not a flood), each with its
severity, the time it was raised and cleared, and an acknowledgement.

An alarm's state is one of ISA-18.2's four: ``normal`` (inactive, acknowledged),
``unacknowledged`` (active, not yet acknowledged), ``acknowledged`` (active,
acknowledged) and ``returned`` (inactive, not yet acknowledged: it stays on the list until
acknowledged).  Severities follow OPC UA's 1-1000 scale.

An alarm is one declaration: :func:`alarm` on the function that says when its condition
holds, read from :class:`AlarmInputs` (what the status knows each period); adding one
is that function, nothing else.

``[alarms]`` in the controller config: ``ssi_high`` and ``stick_fraction_high`` (the
stick-slip severity and the stuck share over the status window that raise
``stick_slip``), ``on_delay_s``, ``off_delay_s``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from rigkit.events import Event, EventKind
from rigkit.settings import Settings, setting

NORMAL, UNACKNOWLEDGED, ACKNOWLEDGED, RETURNED = (
    "normal",
    "unacknowledged",
    "acknowledged",
    "returned",
)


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


@dataclass(frozen=True)
class AlarmInputs:
    """What the alarm conditions read, made each status period (:mod:`controller.status`)."""

    settings: AlarmSettings
    state: str  # the controller's state (controller.operator.STATES)
    standby: bool  # another writer holds the top drive
    drilling: bool  # the bit has reached the request since the engagement
    window_full: bool  # at least half the status window holds estimates
    ssi: float | None
    stick_fraction: float | None
    stuck_s: float  # how long the bit has been stuck without a break, engaged
    window_s: float  # the status window
    mwd_stale: bool  # the bit speed is read from the MWD and none came within the timeout
    surface_silent: bool  # the surface signals are needed and none came within the timeout
    waiting_for_clock: bool  # MWD samples wait for the tool's clock
    mwd_distrusted: bool = False  # the MWD is not believed (controller.safety.MWD_DISTRUSTED)
    request: float = 0.0  # the driller's request [rad/s]
    floor: float = 0.0  # the stick-slip floor at this WOB (controller.floor) [rad/s]


@dataclass(frozen=True)
class AlarmDeclaration:
    """One alarm: its name, OPC UA severity (1-1000), what the driller reads, and the
    condition that raises it."""

    name: str
    severity: int
    message: str
    condition: Callable[[AlarmInputs], bool]


ALARMS: dict[str, AlarmDeclaration] = {}


def alarm(name: str, severity: int, message: str) -> Callable[[Condition], Condition]:
    """Declare an alarm: its condition is the function decorated."""

    def declare(condition: Condition) -> Condition:
        ALARMS[name] = AlarmDeclaration(name, severity, message, condition)
        return condition

    return declare


Condition = Callable[[AlarmInputs], bool]


@alarm("fault", 900, "controller fault, latched until restart: the drive at the fallback speed")
def _fault(x: AlarmInputs) -> bool:
    return x.state == "fault"


@alarm("bit_stalled", 800, "the bit has not turned for a whole status window while engaged")
def _bit_stalled(x: AlarmInputs) -> bool:
    return x.stuck_s >= x.window_s


@alarm("feedback_lost", 800, "bit-speed feedback lost: the drive at the fallback speed")
def _feedback_lost(x: AlarmInputs) -> bool:
    return x.state == "fallback"


@alarm("stick_slip", 700, "stick-slip: severity or stuck share above the alarm limit")
def _stick_slip(x: AlarmInputs) -> bool:
    if not (x.state == "active" and x.drilling and x.window_full):
        return False
    high = x.settings
    return (x.ssi is not None and x.ssi >= high.ssi_high) or (
        x.stick_fraction is not None and x.stick_fraction >= high.stick_fraction_high
    )


@alarm("other_writer", 600, "another writer holds the top drive: our commands are refused")
def _other_writer(x: AlarmInputs) -> bool:
    return x.standby


@alarm("mwd_link", 500, "MWD link silent: no bit-speed sample within the stale timeout")
def _mwd_link(x: AlarmInputs) -> bool:
    return x.mwd_stale


@alarm(
    "mwd_distrusted",
    700,
    "the MWD is not believed (stuck, jumping or against the surface signals): "
    "the bit speed from surface sensing",
)
def _mwd_distrusted(x: AlarmInputs) -> bool:
    return x.mwd_distrusted


@alarm("surface_link", 500, "surface signals silent: no top-drive speed or torque")
def _surface_link(x: AlarmInputs) -> bool:
    return x.surface_silent


@alarm(
    "below_floor",
    200,
    "the request is below the stick-slip floor at this WOB: raise the speed or lower the WOB",
)
def _below_floor(x: AlarmInputs) -> bool:
    return x.state == "active" and x.request < x.floor


@alarm("tool_clock", 300, "the downhole tool's clock is not yet known: samples wait")
def _tool_clock(x: AlarmInputs) -> bool:
    return x.waiting_for_clock


def holding(inputs: AlarmInputs) -> set[str]:
    """The declared alarms whose condition holds."""
    return {name for name, declared in ALARMS.items() if declared.condition(inputs)}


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
        self.alarms = {name: Alarm(name, d.severity, d.message) for name, d in ALARMS.items()}

    def update(self, t_s: float, holding: set[str]) -> list[str]:
        unknown = holding - self.alarms.keys()
        if unknown:
            raise KeyError(f"unknown alarm conditions {sorted(unknown)}")
        events: list[str] = []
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
                events.append(
                    Event(
                        f"alarm raised: {alarm.name} (severity {alarm.severity}): {alarm.message}",
                        EventKind.ALARM_RAISED,
                        alarm.name,
                    )
                )
            else:
                alarm.cleared_s = t_s
                alarm.state = NORMAL if alarm.state == ACKNOWLEDGED else RETURNED
                events.append(
                    Event(f"alarm cleared: {alarm.name}", EventKind.ALARM_CLEARED, alarm.name)
                )
        return events

    def acknowledge(self, t_s: float, name: str, by: str) -> list[str]:
        """Acknowledge one alarm by name, or every shown one with ``all``."""
        if name != "all" and name not in self.alarms:
            return [
                Event(f"operator: refused acknowledge {name!r}: no such alarm", EventKind.REFUSED)
            ]
        chosen = self.alarms.values() if name == "all" else [self.alarms[name]]
        events: list[str] = []
        for alarm in chosen:
            if alarm.state not in (UNACKNOWLEDGED, RETURNED):
                continue
            alarm.state = ACKNOWLEDGED if alarm.state == UNACKNOWLEDGED else NORMAL
            alarm.acknowledged_s, alarm.acknowledged_by = t_s, by
            events.append(
                Event(
                    f"alarm acknowledged: {alarm.name} by {by}",
                    EventKind.ALARM_ACKNOWLEDGED,
                    alarm.name,
                )
            )
        return events or [
            Event(f"operator: acknowledge {name}: nothing to acknowledge", EventKind.OPERATOR)
        ]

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
