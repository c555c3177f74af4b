"""What the commands print and write: JSON on stdout or to a file, signals as CSV."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.evaluation.signals import Signals

CSV_UNITS = {  # each CSV column is named with its unit, as config keys are
    "t": "s",
    "bit_speed": "rad_s",
    "top_drive_speed": "rad_s",
    "torque_on_bit": "n_m",
    "axial_y": "m",
    "surface_speed": "rad_s",
    "surface_torque": "n_m",
}


def write_json(data: Any, path: Path | None) -> None:
    import json

    text = json.dumps(data, indent=2, allow_nan=False)
    if path is None:
        print(text)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")


def write_csv(trace: Signals, path: Path) -> None:
    import numpy as np

    from plant_emulator.stepper import TRACE_COLUMNS

    path.parent.mkdir(parents=True, exist_ok=True)
    columns = trace.columns()
    table = np.column_stack([columns[name] for name in TRACE_COLUMNS])
    header = ",".join(f"{name}_{CSV_UNITS[name]}" for name in TRACE_COLUMNS)
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.9g")
