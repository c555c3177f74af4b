"""The driller's side of the controller: the requested bit speed (range and a maximum rate
of change), engage and hand back, the law in use, and a state a driller understands.

``[operator]`` in the controller config: ``setpoint_rate_rad_s2`` (the request moves at
most this fast), ``min_setpoint_rad_s``/``max_setpoint_rad_s``, ``laws`` (the laws the
operator may switch to; the configured one always), and ``script``: actions at given
times (scenarios write them as ``[[operator]]`` tables), each with ``at_s`` and exactly one
of ``setpoint``, ``engage`` or ``law``.  The same actions come one by one from a live
operator interface.

States: ``standby`` (handed back: the drive holds or ramps to the operator's speed, the
law does not command), ``engaging`` (waiting for a usable bit speed), ``active``
(feedback), ``fallback`` (feedback lost, the drive at the fallback speed) and ``fault``
(latched until restart).  Every change of state is an event with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controller.laws import LAWS
from controller.settings import MAX_DURATION_S, MAX_SPEED_RAD_S, require, require_in

STATES = ("standby", "engaging", "active", "fallback", "fault")


@dataclass(frozen=True)
class OperatorAction:
    """One operator action at ``at_s`` [s from the run's start]: a new requested bit speed
    [rad/s], engage (True) or hand back (False), or another law."""

    at_s: float = 0.0
    setpoint: float | None = None
    engage: bool | None = None
    law: str | None = None

    def __post_init__(self) -> None:
        require_in("operator.at_s", self.at_s, 0.0, MAX_DURATION_S)
        given = [k for k in ("setpoint", "engage", "law") if getattr(self, k) is not None]
        require(
            len(given) == 1,
            f"operator action at {self.at_s:g} s: exactly one of setpoint, engage, law "
            f"(got {', '.join(given) or 'none'})",
        )

    def describe(self) -> str:
        if self.setpoint is not None:
            return f"setpoint {self.setpoint:g} rad/s"
        if self.engage is not None:
            return "engage" if self.engage else "hand back"
        return f"law {self.law}"


@dataclass(frozen=True)
class OperatorSettings:
    setpoint_rate_rad_s2: float = 0.5  # the requested bit speed moves at most this fast
    min_setpoint_rad_s: float = 0.5
    max_setpoint_rad_s: float = 100.0
    laws: list[str] = field(default_factory=list)  # laws the operator may switch to
    script: list[OperatorAction] = field(default_factory=list)  # [[operator]] of a scenario

    def __post_init__(self) -> None:
        require_in("operator.setpoint_rate_rad_s2", self.setpoint_rate_rad_s2, 0.0, 100.0, True)
        require_in("operator.min_setpoint_rad_s", self.min_setpoint_rad_s, 0.0, MAX_SPEED_RAD_S)
        require_in(
            "operator.max_setpoint_rad_s",
            self.max_setpoint_rad_s,
            self.min_setpoint_rad_s,
            MAX_SPEED_RAD_S,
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
