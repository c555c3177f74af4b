"""The driller's side of the controller: the requested bit speed (range and a maximum rate
of change), engage and hand back, the law in use, and a state a driller understands.

``[operator]`` in the controller config: ``setpoint_rate_rad_s2`` (the request moves at
most this fast), ``min_setpoint_rad_s``/``max_setpoint_rad_s``, ``laws`` (the laws the
operator may switch to; the configured one always), and ``script``: actions at given
times (scenarios write them as ``[[operator]]`` tables), each with ``at_s`` and exactly one
of ``setpoint``, ``engage``, ``law``, ``acknowledge`` (an alarm's name, or ``all``) or
``wob_n`` (the driller's weight-on-bit setpoint, for ``[wob]``: :mod:`controller.wob`).
The same actions come one by one from the live operator interfaces (OPC UA, Zenoh, the
web HMI) through an :class:`OperatorInbox`, which the control loop drains every period.

States: ``standby`` (handed back: the drive holds or ramps to the operator's speed, the
law does not command), ``engaging`` (waiting for a usable bit speed), ``active``
(feedback), ``fallback`` (feedback lost, the drive at the fallback speed) and ``fault``
(latched until restart).  Every change of state is an event with its reason.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from controller.laws import LAWS
from rigkit.settings import MAX_DURATION_S, MAX_SPEED_RAD_S, Settings, require, setting

STATES = ("standby", "engaging", "active", "fallback", "fault")


@dataclass(frozen=True)
class OperatorAction(Settings):
    """One operator action at ``at_s`` [s from the run's start]: a new requested bit speed
    [rad/s], engage (True) or hand back (False), another law, or the acknowledgement of
    an alarm (its name, or ``all``)."""

    SECTION = "operator"

    at_s: float = setting(
        0.0, unit="s", ge=0.0, le=MAX_DURATION_S, help="when, from the run's start"
    )
    setpoint: float | None = setting(None, unit="rad/s", help="a new requested bit speed")
    engage: bool | None = setting(None, help="engage (true) or hand back (false)")
    law: str | None = setting(None, help="switch to this law")
    acknowledge: str | None = setting(None, help="acknowledge this alarm, or all")
    wob_n: float | None = setting(None, unit="N", help="the driller's weight-on-bit setpoint")

    def validate(self) -> None:
        given = [k for k in ACTION_KEYS if getattr(self, k) is not None]
        require(
            len(given) == 1,
            f"operator action at {self.at_s:g} s: exactly one of {', '.join(ACTION_KEYS)} "
            f"(got {', '.join(given) or 'none'})",
        )
        kinds: dict[str, type | tuple[type, ...]] = {
            "setpoint": (int, float),
            "engage": bool,
            "law": str,
            "acknowledge": str,
            "wob_n": (int, float),
        }
        for key in given:
            value = getattr(self, key)
            boolean_as_number = key in ("setpoint", "wob_n") and isinstance(value, bool)
            require(
                isinstance(value, kinds[key]) and not boolean_as_number,
                f"operator.{key}: a {_KIND_NAMES[key]}, got {value!r}",
            )

    def describe(self) -> str:
        if self.setpoint is not None:
            return f"setpoint {self.setpoint:g} rad/s"
        if self.engage is not None:
            return "engage" if self.engage else "hand back"
        if self.acknowledge is not None:
            return f"acknowledge {self.acknowledge}"
        if self.wob_n is not None:
            return f"WOB {self.wob_n:g} N"
        return f"law {self.law}"


ACTION_KEYS = ("setpoint", "engage", "law", "acknowledge", "wob_n")
_KIND_NAMES = {
    "setpoint": "number",
    "engage": "boolean",
    "law": "string",
    "acknowledge": "string",
    "wob_n": "number",
}


@dataclass(frozen=True)
class OperatorSettings(Settings):
    SECTION = "operator"

    setpoint_rate_rad_s2: float = setting(
        0.5, unit="rad/s^2", gt=0.0, le=100.0, help="the request moves at most this fast"
    )
    min_setpoint_rad_s: float = setting(
        0.5, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="the lowest request a driller may make"
    )
    max_setpoint_rad_s: float = setting(
        100.0, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="and the highest"
    )
    laws: list[str] = setting(help="laws the operator may switch to", factory=list)
    script: list[OperatorAction] = setting(
        help="timed actions ([[operator]] tables of a scenario)", factory=list
    )

    def validate(self) -> None:
        require(
            self.max_setpoint_rad_s >= self.min_setpoint_rad_s,
            f"operator.max_setpoint_rad_s: must lie in [min_setpoint_rad_s = "
            f"{self.min_setpoint_rad_s:g}, {MAX_SPEED_RAD_S:g}], got {self.max_setpoint_rad_s!r}",
        )
        for name in self.laws:
            require(name in LAWS, f"operator.laws: unknown law {name!r}; known: {sorted(LAWS)}")
        times = [a.at_s for a in self.script]
        require(times == sorted(times), "operator.script: actions must come in time order")


def refusal(action: OperatorAction, settings: OperatorSettings, current_law: str) -> str | None:
    """Why an action cannot be taken, or None."""
    if action.setpoint is not None:
        value = action.setpoint
        lo, hi = settings.min_setpoint_rad_s, settings.max_setpoint_rad_s
        if not (math.isfinite(value) and lo <= value <= hi):
            return f"setpoint {value!r} outside [{lo:g}, {hi:g}] rad/s"
    if action.law is not None and action.law != current_law and action.law not in settings.laws:
        allowed = sorted({current_law, *settings.laws})
        return f"law {action.law!r} not allowed here (allowed: {', '.join(allowed)})"
    return None


class OperatorScript:
    """Scripted actions, handed out as their time comes."""

    def __init__(self, actions: list[OperatorAction]):
        self.actions = list(actions)
        self.next = 0

    def due(self, t_s: float) -> list[OperatorAction]:
        out = []
        while self.next < len(self.actions) and self.actions[self.next].at_s <= t_s + 1e-9:
            out.append(self.actions[self.next])
            self.next += 1
        return out


def action_from(payload: Any) -> OperatorAction:
    """An action from a live interface's JSON object (``{"setpoint": 5.0}``, ...): exactly
    one action key of the right type; anything else is a SettingsError."""
    require(isinstance(payload, dict), f"an operator action is a JSON object, got {payload!r}")
    unknown = sorted(set(payload) - set(ACTION_KEYS))
    require(not unknown, f"operator action: unknown keys {unknown}; known: {list(ACTION_KEYS)}")
    return OperatorAction(**payload)


@dataclass(frozen=True)
class Submitted:
    action: OperatorAction
    origin: str  # the interface and user, e.g. "opcua:driller"
    at_ns: int  # time.monotonic_ns() when it was submitted


class OperatorInbox:
    """Actions from the live interfaces (their threads) to the control loop (its thread).

    Bounded: a flood of writes keeps the newest ``capacity`` and counts what it dropped.
    """

    def __init__(self, capacity: int = 64):
        self._lock = threading.Lock()
        self._queue: deque[Submitted] = deque(maxlen=capacity)
        self._refusals: deque[tuple[str, str]] = deque(maxlen=capacity)
        self.dropped = 0

    def submit(self, action: OperatorAction, origin: str) -> None:
        with self._lock:
            if len(self._queue) == self._queue.maxlen:
                self.dropped += 1
            self._queue.append(Submitted(action, origin, time.monotonic_ns()))

    def drain(self) -> list[Submitted]:
        with self._lock:
            out = list(self._queue)
            self._queue.clear()
        return out

    def refuse(self, what: str, why: str, origin: str) -> None:
        """An action an interface refused before queueing it (out of range, wrong type,
        not allowed now): the loop counts it and logs it with its interface and user."""
        with self._lock:
            if len(self._refusals) == self._refusals.maxlen:
                self.dropped += 1
            self._refusals.append((f"operator: refused {what}: {why}", origin))

    def drain_refusals(self) -> list[tuple[str, str]]:
        with self._lock:
            out = list(self._refusals)
            self._refusals.clear()
        return out
