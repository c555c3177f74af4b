"""How near the controller's stick-slip floor comes to the true one, case by case.

Each case of :mod:`hil.studies.compare_cases` (the plant's well changed, the law told the
nominal well) runs on the runtime engine: the bit engages at 10 rad/s, the driller asks
``request`` at 30 s, 90 s in all, the law (``product``) on a 200 Hz MWD link, 50 ms late,
and the surface signals.  Without a drawworks the controller reads no WOB: it knows the
told well's.  The estimate is the status's ``stick_slip_floor_rad_s`` at the end; the
true floor is the linear slope criterion (:func:`controller.floor.stick_slip_floor`) on
the plant's own friction, the one ``stickslip map`` reproduces to a grid step (docs/wob.md).

    .venv/bin/python -m hil.studies.floor_check [--request RAD_S] [CASE ...]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any

from controller.floor import well_floor
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import scenario_from_mapping
from hil.studies.compare_cases import CASES
from rigkit.well import Well, default_well

FLOOR_CASES = ("nominal", "wob0.7", "wob1.3", "fric_steep", "fric_flat")
TOLD = "the nominal well (the paper's), no WOB reading; MWD 200 Hz, 50 ms late, and surface"


@dataclass(frozen=True)
class FloorCheck:
    case: str
    true_floor: float
    estimate: float
    identified: bool  # the friction map's own curve, not the told shape

    @property
    def error(self) -> float:
        return self.estimate / self.true_floor - 1.0 if self.true_floor > 0.0 else 0.0


def check(case: str, request: float = 3.5, well: Well | None = None) -> FloorCheck:
    """One case's run and the floor the controller shows at its end."""
    setup = CASES[case](well or default_well())
    tables: dict[str, Any] = {
        "scenario": {"omega0": 10.0, "duration_s": 90.0},
        "law": {"mode": "product", "setpoint": 10.0},
        "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
        "loop": {"rate_hz": 100.0, "mode": "lockstep"},
        "operator": [{"at_s": 30.0, "setpoint": request}],
    }
    for section, body in setup.tables.items():
        tables[section] = {**tables.get(section, {}), **body} if isinstance(body, dict) else body
    scenario = scenario_from_mapping(tables, case, well=setup.plant_well, law_well=setup.law_well)
    run = run_virtual(scenario)
    shown = run.statuses[-1]["stick_slip_floor_rad_s"]
    identified = run.controller.core.friction_map.curve().identified
    return FloorCheck(case, well_floor(setup.plant_well), shown, identified)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--request", type=float, default=3.5, help="the request at 30 s")
    parser.add_argument("cases", nargs="*", default=list(FLOOR_CASES))
    args = parser.parse_args()
    print(f"law told: {TOLD}; request {args.request:g} rad/s at 30 s of 90 s")
    print(f"{'case':12s} {'true':>7s} {'shown':>7s} {'error':>7s}  curve")
    for case in args.cases:
        c = check(case, args.request)
        curve = "measured" if c.identified else "told shape"
        print(f"{c.case:12s} {c.true_floor:7.3f} {c.estimate:7.3f} {c.error:+7.1%}  {curve}")


if __name__ == "__main__":
    main()
