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

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.alarms import AlarmSettings, AlarmTable
from rigkit.settings import Settings, setting
from rigkit.wire import CommandSource

SOURCES = {"mwd": "mwd", "surface": "observer", "fused": "fused"}
DRILLING_SHARE = 0.8


@dataclass(frozen=True)
class StatusSettings(Settings):
    SECTION = "status"

    window_s: float = setting(
        10.0, unit="s", ge=0.5, le=600.0, help="the stick-slip severity's sliding window"
    )
    rate_hz: float = setting(
        10.0, unit="Hz", ge=0.1, le=100.0, help="how often the status is made, published, traced"
    )


def severity(z: np.ndarray, stick_threshold: float) -> tuple[float | None, float | None]:
    """SSI and stick fraction of the estimates ``z``; (None, None) with none, and no SSI
    while the mean is not positive (a stalled bit has no severity)."""
    if z.size == 0:
        return None, None
    mean = float(np.mean(z))
    ssi = float((np.max(z) - np.min(z)) / (2.0 * mean)) if mean > 0.0 else None
    return ssi, float(np.mean(z <= stick_threshold))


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

    def conditions(self, core: Any, now_ns: int, waiting_for_clock: bool) -> set[str]:
        """The alarm conditions that hold now."""
        holding = set()
        if core.state == "fault":
            holding.add("fault")
        elif core.state == "fallback":
            holding.add("feedback_lost")
        if core.standby:
            holding.add("other_writer")
        enough = len(self.window) * core.period_s >= 0.5 * self.settings.window_s
        if core.state == "active" and self.drilling and enough:
            high = self.alarms.settings
            if (self.ssi is not None and self.ssi >= high.ssi_high) or (
                self.stick_fraction is not None and self.stick_fraction >= high.stick_fraction_high
            ):
                holding.add("stick_slip")
        if self.stuck_s >= self.settings.window_s:
            holding.add("bit_stalled")
        reads_mwd = core.law.reads_bit_speed and core.settings.sensing != "surface"
        if reads_mwd and core.gate.stale(now_ns):
            holding.add("mwd_link")
        if core.needs_surface and core.surface_silent(now_ns):
            holding.add("surface_link")
        if waiting_for_clock:
            holding.add("tool_clock")
        return holding

    def report(
        self, t_s: float, now_ns: int, core: Any, result: Any, clock: dict[str, Any], waiting: int
    ) -> tuple[dict[str, Any], list[str]]:
        """The status now, and the alarm events it brings."""
        self.ssi, self.stick_fraction = severity(
            np.fromiter(self.window, float, len(self.window)), self.stick_threshold
        )
        events = self.alarms.update(t_s, self.conditions(core, now_ns, waiting > 0))
        z = result.z_delayed
        known = math.isfinite(z)
        status = {
            "t_s": t_s,
            "state": core.state,
            "state_reason": core.state_reason,
            "engaged": not core.disengaged,
            "law": core.settings.mode,
            "laws": sorted({core.settings.mode, *core.operator.laws}),
            "setpoint_request": core.setpoint_target,
            "setpoint_applied": core.setpoint,
            "setpoint_range": [core.operator.min_setpoint_rad_s, core.operator.max_setpoint_rad_s],
            "setpoint_rate_rad_s2": core.operator.setpoint_rate_rad_s2,
            "bit_speed": z if known else None,
            "bit_speed_source": SOURCES[core.settings.sensing] if known else "none",
            "top_drive_speed": core.top_drive_speed,
            "top_drive_command": result.command,
            "command_source": CommandSource.NAMES[result.source],
            "ssi": self.ssi,
            "stick_fraction": self.stick_fraction,
            "window_s": len(self.window) * core.period_s,
            "mwd_age_s": _age_s(now_ns, core.gate.last_accept_ns),
            "surface_age_s": _age_s(now_ns, core.last_surface_ns),
            "stale_timeout_s": core.safety.stale_timeout_s,
            "clock_offset_s": clock.get("offset_estimate_s"),
            "clock_reliable": clock.get("reliable"),
            "alarms": self.alarms.shown(),
            "alarms_active": self.alarms.active_count,
            "alarms_unacknowledged": self.alarms.unacknowledged_count,
        }
        return status, events
