"""The top drive as an actuator: speed range, acceleration limit, NaN refused."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_emulator.jit import njit
from rigkit.settings import MAX_ACCELERATION, MAX_SPEED_RAD_S, Settings, require, setting


@dataclass(frozen=True)
class ActuatorSettings(Settings):
    SECTION = "actuator"

    min_speed: float = setting(
        0.0, unit="rad/s", ge=0.0, le=MAX_SPEED_RAD_S, help="the drive's lowest speed"
    )
    max_speed: float = setting(
        150.0, unit="rad/s", gt=0.0, le=MAX_SPEED_RAD_S, help="the drive's highest speed"
    )
    max_acceleration: float = setting(
        80.0, unit="rad/s^2", gt=0.0, le=MAX_ACCELERATION, help="the drive's acceleration limit"
    )

    def validate(self) -> None:
        require(self.min_speed < self.max_speed, "actuator.min_speed: must be below max_speed")


@njit(cache=True)
def ramp_steps(speed: float, target: float, step: float, out: np.ndarray) -> float:
    """The velocity source's speed at the end of each of ``len(out)`` steps, moving toward
    ``target`` by at most ``step`` a step (the same arithmetic as :meth:`TopDrive.advance`)."""
    for i in range(out.shape[0]):
        speed += min(max(target - speed, -step), step)
        out[i] = speed
    return speed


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
