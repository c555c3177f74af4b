"""Units at the edges: what a user types and reads may be rpm, ft lbf and klbf; inside
everything is SI (rad/s, N m, N), and so are every JSON file and trace.

``--units si`` (default) or ``--units field`` on the commands that take or show speeds,
torques and forces: flags are read in the chosen units, plots and text are drawn in them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
FT_LBF_PER_N_M = 1.0 / 1.3558179483314004
KLBF_PER_N = 1.0 / 4448.2216152605


@dataclass(frozen=True)
class Units:
    """A unit system: a label and a factor (shown = factor x SI) for each quantity."""

    name: str
    speed: tuple[str, float]
    torque: tuple[str, float]
    force: tuple[str, float]

    def show(self, quantity: str, si_value: float) -> float:
        return si_value * getattr(self, quantity)[1]

    def si(self, quantity: str, shown_value: float) -> float:
        return shown_value / getattr(self, quantity)[1]

    def label(self, quantity: str) -> str:
        return getattr(self, quantity)[0]


UNITS = {
    "si": Units("si", ("rad/s", 1.0), ("N m", 1.0), ("N", 1.0)),
    "field": Units(
        "field", ("rpm", RPM_PER_RAD_S), ("ft lbf", FT_LBF_PER_N_M), ("klbf", KLBF_PER_N)
    ),
}
SI = UNITS["si"]
