"""A change of formation: the rock under the bit changes at ``at_s``, and with it the
bit's friction (4)-(5) and the weight on bit.  The plant's ``[[formation]]`` tables (in a
scenario); the controller is never told.

Each change gives any of the well's bit keys that change; the others keep their value of
the moment before.  The plant applies a change at the first step at or after ``at_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from rigkit.settings import MAX_DURATION_S, Settings, require, setting
from rigkit.well import Well

CHANGEABLE = (
    "weight_on_bit_n",
    "mu_static",
    "mu_coulomb",
    "stribeck_decay",
    "stribeck_velocity_rad_s",
)


@dataclass(frozen=True)
class FormationChange(Settings):
    """One ``[[formation]]`` table."""

    SECTION = "formation"

    at_s: float = setting(unit="s", ge=0.0, le=MAX_DURATION_S, help="when the rock changes")
    weight_on_bit_n: float | None = setting(
        None, unit="N", ge=1.0, le=5e6, help="the weight on bit from then on"
    )
    mu_static: float | None = setting(None, gt=0.0, lt=1.0, help="mu_sb from then on")
    mu_coulomb: float | None = setting(None, gt=0.0, lt=1.0, help="mu_cb from then on")
    stribeck_decay: float | None = setting(None, gt=0.0, lt=1.0, help="gamma_b from then on")
    stribeck_velocity_rad_s: float | None = setting(
        None, unit="rad/s", ge=1e-3, le=100.0, help="v_f from then on"
    )

    def validate(self) -> None:
        require(
            any(getattr(self, key) is not None for key in CHANGEABLE),
            f"formation at {self.at_s:g} s: give one or more of {', '.join(CHANGEABLE)}",
        )

    def changes(self) -> dict[str, Any]:
        return {key: getattr(self, key) for key in CHANGEABLE if getattr(self, key) is not None}

    def apply(self, well: Well) -> Well:
        """``well`` in the new rock (checked like a loaded well: mu_cb <= mu_sb, ...)."""
        return well.with_changes(**self.changes())


def check_schedule(changes: list[FormationChange], well: Well) -> None:
    """Changes in time order, each leaving a physical well; an error names the change."""
    times = [c.at_s for c in changes]
    require(times == sorted(times), "formation: the changes must come in time order")
    for change in changes:
        try:
            well = change.apply(well)
        except ValueError as exc:
            raise type(exc)(f"formation at {change.at_s:g} s: {exc}") from None


def change_steps(
    changes: list[FormationChange], well: Well, step_s: float
) -> list[tuple[int, Well]]:
    """Each change as (k, the well from then on): the plant applies it before step k, the
    first at or after ``at_s`` (the emulator's rule, on a grid of ``step_s``)."""
    out, k_step_ns = [], step_s * 1e9
    for change in changes:
        well = change.apply(well)
        k = max(0, math.ceil((change.at_s * 1e9 - 1.0) / k_step_ns))
        out.append((k, well))
    return out
