"""The top drive as an actuator: speed range, acceleration limit, NaN refused."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rigkit.settings import MAX_ACCELERATION, MAX_SPEED_RAD_S, require, require_in


@dataclass(frozen=True)
class ActuatorSettings:
    min_speed: float = 0.0
    max_speed: float = 150.0
    max_acceleration: float = 80.0  # rad/s^2

    def __post_init__(self) -> None:
        require_in("actuator.min_speed", self.min_speed, 0.0, MAX_SPEED_RAD_S)
        require_in("actuator.max_speed", self.max_speed, 0.0, MAX_SPEED_RAD_S, lo_open=True)
        require(self.min_speed < self.max_speed, "actuator.min_speed: must be below max_speed")
        require_in(
            "actuator.max_acceleration", self.max_acceleration, 0.0, MAX_ACCELERATION, lo_open=True
        )


class TopDrive:
    """Follows the last valid command at bounded acceleration; holds it if commands stop."""

    def __init__(self, settings: ActuatorSettings, initial_speed: float):
        self.settings = settings
        self.speed = self._clip(initial_speed)
        self.target = self.speed
        self.refused = 0

    def _clip(self, value: float) -> float:
        return min(max(value, self.settings.min_speed), self.settings.max_speed)

    def command(self, omega: float) -> bool:
        """Accept a new target; NaN or infinite ones are refused and counted."""
        if not math.isfinite(omega):
            self.refused += 1
            return False
        self.target = self._clip(omega)
        return True

    def advance(self, dt: float, upgoing: float = 0.0) -> float:
        """The speed at the end of the next step ``dt`` (``upgoing``, the string's wave at
        the top, moves a drive with inertia; this velocity source ignores it)."""
        step = self.settings.max_acceleration * dt
        self.speed += min(max(self.target - self.speed, -step), step)
        return self.speed
