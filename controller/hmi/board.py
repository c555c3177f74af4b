"""The status board between the control loop and the HMI servers.

The loop posts its status every status period (:mod:`controller.status`); the servers
read the newest one, and hand the driller's writes to the loop's
:class:`~controller.operator.OperatorInbox` once :meth:`StatusBoard.submit` has checked
them against the operator settings (a refused write is answered at once, never queued).
Alarm changes are kept as a numbered log so that each server sends every change once,
and the last ``TREND_S`` of the trend's speeds so that a page opened mid-run draws the
minute before it at once.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Any

from controller.hmi.settings import HmiSettings
from controller.hmi.users import Users
from controller.operator import OperatorAction, OperatorInbox, OperatorSettings, refusal
from controller.wob import driller_wob_refusal

ALARM_LOG = 256
TREND_S = 60.0  # the web HMI's trend: the last minute
TREND_KEYS = ("bit_speed", "top_drive_speed", "setpoint_applied")


def json_safe(value: Any) -> Any:
    """JSON has no NaN: a non-finite number is shown as unknown (null)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def _speed(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) else math.nan


class StatusBoard:
    def __init__(self, inbox: OperatorInbox, operator: OperatorSettings, law: str):
        self.inbox = inbox
        self.operator = operator
        self._lock = threading.Lock()
        self._status: dict[str, Any] = {"state": "engaging", "law": law, "alarms": []}
        self._alarm_states: dict[str, str] = {}
        self.alarm_log: deque[tuple[int, dict[str, Any]]] = deque(maxlen=ALARM_LOG)
        self._alarm_seq = 0
        self.version = 0
        self._trend: deque[tuple[float, ...]] = deque()  # (t_s, *TREND_KEYS)

    def post(self, status: dict[str, Any]) -> None:
        """The loop's newest status (called from the control thread)."""
        with self._lock:
            self._status = status
            self.version += 1
            self._remember(status)
            shown = {a["name"]: a for a in status.get("alarms", [])}
            for name in set(shown) | set(self._alarm_states):
                alarm = shown.get(name, {"name": name, "state": "normal", "active": False})
                if self._alarm_states.get(name, "normal") != alarm["state"]:
                    self._alarm_seq += 1
                    self.alarm_log.append((self._alarm_seq, dict(alarm)))
                    self._alarm_states[name] = alarm["state"]

    def status(self) -> dict[str, Any]:
        with self._lock:
            return self._status

    def _remember(self, status: dict[str, Any]) -> None:
        t = status.get("t_s")
        if not isinstance(t, (int, float)) or (self._trend and t <= self._trend[-1][0]):
            return
        self._trend.append((float(t), *(_speed(status.get(key)) for key in TREND_KEYS)))
        while self._trend[0][0] < t - TREND_S:
            self._trend.popleft()

    def trend(self) -> dict[str, list[float]]:
        """The trend's last ``TREND_S``: ``t_s`` and each of ``TREND_KEYS``, oldest first
        (an unknown speed is NaN)."""
        with self._lock:
            rows = list(self._trend)
        columns = list(zip(*rows, strict=True)) if rows else [()] * (1 + len(TREND_KEYS))
        return {key: list(col) for key, col in zip(("t_s", *TREND_KEYS), columns, strict=True)}

    def alarm_changes(self, after: int) -> list[tuple[int, dict[str, Any]]]:
        with self._lock:
            return [(seq, a) for seq, a in self.alarm_log if seq > after]

    def submit(self, action: OperatorAction, origin: str) -> str | None:
        """Queue the action for the loop, or say why it is refused."""
        status = self.status()
        why = refusal(action, self.operator, str(status.get("law", "")))
        if why is None and action.wob_n is not None:
            why = driller_wob_refusal(action.wob_n, str(status.get("wob_mode", "off")))
        if why is None:
            self.inbox.submit(action, origin)
        else:
            self.inbox.refuse(action.describe(), why, origin)
        return why


class BoardServer:
    """What each HMI server holds: its settings, the board, the users and its period."""

    def __init__(self, settings: HmiSettings, board: StatusBoard, users: Users, rate_hz: float):
        self.settings = settings
        self.board = board
        self.users = users
        self.period_s = 1.0 / rate_hz
