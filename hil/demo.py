"""The main job: the paper's open- and closed-loop runs on the embedded default well."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hil.figures import write_paper_figures
from plant_emulator.well import Well

DEMO_DURATION_S = 40.0


def run_demo(well: Well, out: Path) -> dict[str, Any]:
    """Write the figures, their metrics and ``summary.json`` into ``out``."""
    table = write_paper_figures(well, out, DEMO_DURATION_S)
    summary = {"runs": table, "figures_dir": str(out), "duration_s": DEMO_DURATION_S}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
