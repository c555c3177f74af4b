"""docs/traces.md lists every entity a run's .rrd holds, as rigkit/trace_layout.py declares
it, and every series the controller traces is declared there."""

from __future__ import annotations

import re
from pathlib import Path

from controller.runtime import SAMPLE_LATENCY_PATH, STATUS_PATHS, TRACE_PATHS
from rigkit.trace_layout import BLUEPRINT, ENTITIES

DOCS = Path(__file__).resolve().parents[2] / "docs" / "traces.md"


def test_the_documented_entities_are_the_declared_ones():
    rows = re.findall(r"^\| `([^`]+)` \| (.+) \| ([^|]+?) \|$", DOCS.read_text(), re.MULTILINE)
    assert {path: (meaning, unit) for path, meaning, unit in rows} == ENTITIES


def test_every_traced_and_shown_series_is_declared():
    traced = (*TRACE_PATHS, *STATUS_PATHS, SAMPLE_LATENCY_PATH)
    shown = [path for _, paths in BLUEPRINT for path in paths]
    assert set(traced) | set(shown) <= set(ENTITIES)
