"""What the driller sees: the controller's live status, made every status period.

* stick-slip severity over the last ``status.window_s`` of bit-speed estimates (the
  z(t - tau) the law used): SSI = (max z - min z) / (2 mean z), and the stick fraction,
  the share of estimates at or below the law's ``stick_threshold``.  The window starts
  again at each engagement and fills once the bit has first reached ``DRILLING_SHARE``
  of the request: a start from rest is not stick-slip, and raises no alarm;
* the bit-speed estimate and its source (``mwd``, ``observer`` from the surface signals,
  ``fused``; ``none`` while there is no usable value), the command and its source;
* link health: the age of the newest accepted MWD sample and surface sample, and whether
  each is within ``safety.stale_timeout_s``; the tool's clock-offset estimate;
* the state (:mod:`controller.operator`) with the reason of its last change, and the
  alarms (:mod:`controller.alarms`) the status raises.

``[status]`` in the controller config: ``window_s`` and ``rate_hz`` (how often the status
is made, published on the operator interfaces and traced).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from controller.alarms import AlarmInputs, AlarmSettings, AlarmTable, holding
from controller.core import STARTUP_REPORT_S, ControllerCore, TickResult
from controller.floor import at_weight_on_bit, floor_curve, max_wob_for_request, stick_slip_floor
from controller.wob import WobAssist
from rigkit.settings import Settings, setting
from rigkit.wire import CommandSource

SOURCES = {"mwd": "mwd", "surface": "observer", "fused": "fused"}
DRILLING_SHARE = 0.8


def _lost_or_overdue(core: ControllerCore, heard_ns: int | None) -> bool:
    """A silent link is an alarm once it has been heard and went silent, or when it has
    not been heard ``STARTUP_REPORT_S`` into the start: a service that starts before its
    peers is waiting, not failing."""
    return heard_ns is not None or core.startup_s >= STARTUP_REPORT_S


@dataclass(frozen=True)
class StatusSettings(Settings):
    SECTION = "status"

    window_s: float = setting(
        10.0, unit="s", ge=0.5, le=600.0, help="the stick-slip severity's sliding window"
    )
    rate_hz: float = setting(
        10.0, unit="Hz", ge=0.1, le=100.0, help="how often the status is made, published, traced"
    )


@dataclass(frozen=True)
class OperatorCounts:
    """The operator actions of the run so far, on every interface."""

    taken: int = setting(help="actions taken")
    refused: int = setting(help="actions refused, with their reason in the events")
    dropped: int = setting(help="actions dropped by a full inbox (a flood)")
    last_event: str = setting(help="what the last action did")
    delay_ms_max: float | None = setting(unit="ms", help="the longest from submission to the loop")


@dataclass(frozen=True)
class Status:
    """The driller's status, made every status period: traced, published as JSON on the
    operator interfaces (OPC UA, the Zenoh status key, the web HMI) with these keys."""

    t_s: float = setting(unit="s", help="time since the run's start")
    state: str = setting(help="standby, engaging, active, fallback or fault")
    state_reason: str = setting(help="why the state last changed")
    engaged: bool = setting(help="feedback asked for (false: handed back)")
    law: str = setting(help="the law in use")
    laws: list[str] = setting(help="the laws the driller may switch to")
    setpoint_request: float = setting(unit="rad/s", help="the driller's request")
    setpoint_applied: float = setting(unit="rad/s", help="the request the law follows (ramped)")
    setpoint_range: list[float] = setting(unit="rad/s", help="the requests a driller may make")
    setpoint_rate_rad_s2: float = setting(unit="rad/s^2", help="how fast the applied request moves")
    bit_speed: float | None = setting(unit="rad/s", help="the bit-speed estimate z(t - tau)")
    bit_speed_source: str = setting(help="mwd, observer, fused or none")
    top_drive_speed: float | None = setting(unit="rad/s", help="the top drive's measured speed")
    top_drive_command: float = setting(unit="rad/s", help="the command published")
    command_source: str = setting(help="feedback, hold, fallback, startup, ...")
    ssi: float | None = setting(help="stick-slip severity over the window")
    stick_fraction: float | None = setting(help="stuck share of the window")
    stick_slip_floor_rad_s: float = setting(
        unit="rad/s", help="the lowest bit speed held at this WOB, on the friction the law knows"
    )
    max_wob_for_request_n: float | None = setting(
        unit="N", help="the highest WOB at which the request is above the floor (None: any)"
    )
    weight_on_bit_n: float = setting(
        unit="N", help="the WOB the law's friction is read at (the drawworks' with [wob])"
    )
    wob_mode: str = setting(help="[wob] mode: off, advise or command")
    wob_setpoint_n: float = setting(unit="N", help="the driller's WOB setpoint")
    wob_command_n: float | None = setting(
        unit="N", help="the WOB commanded to the drawworks (None: [wob] off)"
    )
    request_floor_rad_s: float = setting(
        unit="rad/s",
        help="[wob] command: no lower request is given the law while the WOB comes off",
    )
    floor_curve: list[list[float]] = setting(
        help="the stick-slip boundary: [WOB [N], floor [rad/s]] from 0.25 to 2 times the WOB"
    )
    window_s: float = setting(unit="s", help="the window the severity covers so far")
    mwd_age_s: float | None = setting(unit="s", help="age of the newest accepted MWD sample")
    surface_age_s: float | None = setting(unit="s", help="age of the newest surface sample")
    stale_timeout_s: float = setting(unit="s", help="older than this is stale")
    clock_offset_s: float | None = setting(unit="s", help="the tool's clock ahead of ours")
    clock_reliable: bool | None = setting(help="the offset estimate is trusted")
    alarms: list[dict[str, Any]] = setting(help="the alarms shown, highest severity first")
    alarms_active: int = setting(help="alarms active")
    alarms_unacknowledged: int = setting(help="alarms not yet acknowledged")
    operator: OperatorCounts = setting(help="the operator's actions so far")
    ticks: int = setting(help="control periods run")
    period_s: float = setting(unit="s", help="the control period")

    def as_dict(self) -> dict[str, Any]:
        """The published form (JSON-ready)."""
        return dataclasses.asdict(self)


def severity(z: np.ndarray, stick_threshold: float) -> tuple[float | None, float | None]:
    """SSI and stick fraction of the estimates ``z``; (None, None) with none, and no SSI
    while the mean is not positive (a stalled bit has no severity)."""
    if z.size == 0:
        return None, None
    mean = float(np.mean(z))
    ssi = float((np.max(z) - np.min(z)) / (2.0 * mean)) if mean > 0.0 else None
    return ssi, float(np.mean(z <= stick_threshold))


class FloorView(NamedTuple):
    """The stick-slip floor as the status shows it, worked on one friction estimate."""

    floor: float  # the lowest bit speed held at this WOB [rad/s]
    max_wob: float  # the highest WOB for the driller's request [N]
    weight_on_bit: float  # the WOB the friction is read at [N]
    curve: list[list[float]]  # the boundary: [WOB [N], floor [rad/s]]


def floor_of(core: ControllerCore) -> FloorView:
    """The stick-slip floor, the highest WOB for the driller's request and the boundary
    around the WOB, on the friction the controller has measured (:mod:`controller.friction_map`)
    and the impedance of the well it was told."""
    friction = core.friction()
    impedance = core.impedance
    return FloorView(
        stick_slip_floor(friction, impedance),
        max_wob_for_request(friction, impedance, core.setpoint_target),
        friction.weight_on_bit_n,
        floor_curve(friction, impedance),
    )


def _age_s(now_ns: int, last_ns: int | None) -> float | None:
    return None if last_ns is None else max(now_ns - last_ns, 0) * 1e-9


class StatusMonitor:
    """Keeps the window of estimates tick by tick; :meth:`report` makes the status."""

    def __init__(
        self,
        settings: StatusSettings,
        alarms: AlarmSettings,
        period_s: float,
        stick_threshold: float,
    ):
        self.settings = settings
        self.every = max(1, round(1.0 / (settings.rate_hz * period_s)))
        self.window: deque[float] = deque(maxlen=max(2, round(settings.window_s / period_s)))
        self.stick_threshold = stick_threshold
        self.alarms = AlarmTable(alarms)
        self.ssi: float | None = None
        self.stick_fraction: float | None = None
        self.drilling = False  # the bit has reached the request since the engagement
        self.stuck_s = 0.0  # how long the bit has been stuck without a break, engaged
        self.period_s = period_s
        self.last_floor: float | None = None  # the floor the last status showed
        self._state = ""

    def observe(self, z: float, state: str, setpoint: float) -> None:
        if state != self._state:
            self._state = state
            if state == "active":
                self.window.clear()
                self.drilling = False
        if not math.isfinite(z):
            return
        stuck = state == "active" and z <= self.stick_threshold
        self.stuck_s = self.stuck_s + self.period_s if stuck else 0.0
        self.drilling = self.drilling or z >= DRILLING_SHARE * setpoint
        if self.drilling or state != "active":
            self.window.append(z)

    def due(self, tick: int) -> bool:
        return tick % self.every == 0

    def alarm_inputs(
        self, core: ControllerCore, now_ns: int, waiting: bool, floor: float | None = None
    ) -> AlarmInputs:
        """What the alarm conditions read now (``floor``: the stick-slip floor, when the
        caller has worked it out already)."""
        reads_mwd = core.law.reads_bit_speed and core.settings.sensing != "surface"
        return AlarmInputs(
            request=core.setpoint_target,
            floor=floor_of(core).floor if floor is None else floor,
            settings=self.alarms.settings,
            state=core.state,
            standby=core.standby,
            drilling=self.drilling,
            window_full=len(self.window) * core.period_s >= 0.5 * self.settings.window_s,
            ssi=self.ssi,
            stick_fraction=self.stick_fraction,
            stuck_s=self.stuck_s,
            window_s=self.settings.window_s,
            mwd_stale=reads_mwd
            and core.gate.stale(now_ns)
            and _lost_or_overdue(core, core.gate.last_accept_ns),
            surface_silent=core.needs_surface
            and core.surface_silent(now_ns)
            and _lost_or_overdue(core, core.last_surface_ns),
            waiting_for_clock=waiting,
            mwd_distrusted=bool(core.distrusted),
        )

    def conditions(
        self,
        core: ControllerCore,
        now_ns: int,
        waiting_for_clock: bool,
        floor: float | None = None,
    ) -> set[str]:
        """The alarms whose condition holds now."""
        return holding(self.alarm_inputs(core, now_ns, waiting_for_clock, floor))

    def report(
        self,
        t_s: float,
        now_ns: int,
        core: ControllerCore,
        result: TickResult,
        clock: dict[str, Any],
        waiting: int,
        operator: OperatorCounts,
        ticks: int,
        wob: WobAssist,
    ) -> tuple[Status, list[str]]:
        """The status now, and the alarm events it brings."""
        self.ssi, self.stick_fraction = severity(
            np.fromiter(self.window, float, len(self.window)), self.stick_threshold
        )
        floor, max_wob, weight_on_bit, curve = floor_of(core)
        self.last_floor = floor
        reachable = floor  # the alarm: below the floor at the lowest WOB the law may command
        if wob.commanding:
            lowest = wob.settings.min_fraction * wob.driller
            friction = at_weight_on_bit(core.friction(), lowest)
            reachable = stick_slip_floor(friction, core.impedance)
        events = self.alarms.update(t_s, self.conditions(core, now_ns, waiting > 0, reachable))
        z = result.z_delayed
        known = math.isfinite(z)
        status = Status(
            t_s=t_s,
            state=core.state,
            state_reason=core.state_reason,
            engaged=not core.disengaged,
            law=core.settings.mode,
            laws=sorted({core.settings.mode, *core.operator.laws}),
            setpoint_request=core.setpoint_target,
            setpoint_applied=core.setpoint,
            setpoint_range=[core.operator.min_setpoint_rad_s, core.operator.max_setpoint_rad_s],
            setpoint_rate_rad_s2=core.operator.setpoint_rate_rad_s2,
            bit_speed=z if known else None,
            bit_speed_source=SOURCES[core.settings.sensing] if known else "none",
            top_drive_speed=core.top_drive_speed,
            top_drive_command=result.command,
            command_source=CommandSource.NAMES[result.source],
            ssi=self.ssi,
            stick_fraction=self.stick_fraction,
            stick_slip_floor_rad_s=floor,
            max_wob_for_request_n=max_wob if math.isfinite(max_wob) else None,
            weight_on_bit_n=weight_on_bit,
            wob_mode=wob.mode,
            wob_setpoint_n=wob.driller,
            wob_command_n=None if wob.mode == "off" else wob.command,
            request_floor_rad_s=core.request_floor,
            floor_curve=curve,
            window_s=len(self.window) * core.period_s,
            mwd_age_s=_age_s(now_ns, core.gate.last_accept_ns),
            surface_age_s=_age_s(now_ns, core.last_surface_ns),
            stale_timeout_s=core.safety.stale_timeout_s,
            clock_offset_s=clock.get("offset_estimate_s"),
            clock_reliable=clock.get("reliable"),
            alarms=self.alarms.shown(),
            alarms_active=self.alarms.active_count,
            alarms_unacknowledged=self.alarms.unacknowledged_count,
            operator=operator,
            ticks=ticks,
            period_s=core.period_s,
        )
        return status, events
