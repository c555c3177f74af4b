"""The key reference (``docs/reference.md``) and the config files' JSON Schemas
(``deploy/config/schema/``), generated from the declarations so they cannot drift.

Every key of the services' configs, of a well file and of every law's tuning table, with
its type, default, unit, range and meaning as its field declares them
(:mod:`rigkit.settings.declare`); then the scenario sections and the built-in scenarios.
Regenerate with ``python -m hil.reference`` (writes both); a test holds the files equal
to what the code declares.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from controller.alarms import ALARMS
from controller.config import ControllerConfig
from controller.laws import LAWS
from controller.operator import OperatorAction
from controller.status import OperatorCounts, Status
from hil.scenarios.expectation import Expectation
from plant_emulator.config import PlantConfig
from plant_emulator.formation import FormationChange
from rigkit.router.service import RouterConfig
from rigkit.settings.describe import KeyRow, config_schema, key_rows, walk
from rigkit.well import Well

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO / "docs" / "reference.md"
SCHEMA_FOLDER = REPO / "deploy" / "config" / "schema"
CONFIGS: tuple[tuple[str, str, type], ...] = (
    ("controller", "Controller (`stickslip-controller --config FILE`)", ControllerConfig),
    ("plant", "Plant emulator (`stickslip-plant --config FILE`)", PlantConfig),
    ("router", "Router (`stickslip-router --config FILE`)", RouterConfig),
)


def _shown(value: Any) -> str:
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if value is None:
        return ""
    return f"`{value!r}`"


def _table(rows: Sequence[KeyRow]) -> list[str]:
    head = ["| key | type | default | unit | range | meaning |", "|---|---|---|---|---|---|"]
    cells = ((f"`{r.key}`", r.type, _shown(r.default), r.unit, r.range, r.help) for r in rows)
    return head + ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in cells]


def _doc(cls: type) -> str:
    doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
    return "" if doc.startswith(cls.__name__ + "(") else doc


def _config_lines(title: str, config: type) -> list[str]:
    lines = [f"## {title}", ""]
    for key, cls in walk(config):
        rows = key_rows(cls, key)
        if not rows or key.startswith("law."):  # the laws' tables have a part of their own
            continue
        lines += [f"### [{key}]", ""]
        if _doc(cls):
            lines += [_doc(cls), ""]
        lines += [*_table(rows), ""]
    return lines


def _well_rows() -> list[KeyRow]:
    from dataclasses import fields

    from rigkit.settings.declare import spec_of
    from rigkit.well import NUMERIC_FIELDS, TOML_KEY

    rows = []
    for f in fields(Well):
        spec = spec_of(f)
        assert spec is not None
        section, key = f.metadata[TOML_KEY]
        kind, default = ("float", None) if f.name in NUMERIC_FIELDS else ("string", f.default)
        rows.append(
            KeyRow(f"{section}.{key}", kind, default, spec.unit, spec.range_text(), spec.help)
        )
    return rows


def reference() -> str:
    from hil.scenarios.library import scenario_catalogue
    from hil.scenarios.scenario import CONTROLLER_SECTIONS, PLANT_SECTIONS

    lines = [
        "# Key reference",
        "",
        "Generated from the declarations by `python -m hil.reference` (a test holds this file",
        "equal to them). Every value is SI unless its unit says otherwise. A key outside its",
        "range, or an unknown key, is a config error naming the key (exit 2). Rules that tie",
        "two keys together are checked too, and stated in the error. Each config file has a",
        "JSON Schema in `deploy/config/schema/`, installed beside the configs (an editor that",
        "validates TOML reads it from a first line `#:schema ./schema/controller.schema.json`).",
        "",
        "Contents: the controller, plant and router configs, each law's tuning table",
        "(`[law.NAME]`), the driller's status and alarms, a well file, the scenario sections",
        "and the built-in scenarios.",
        "",
    ]
    for _, title, config in CONFIGS:
        lines += _config_lines(title, config)
    lines += ["## Law tuning (`[law.NAME]`, the table of each law)", ""]
    for name in sorted(LAWS):
        law = LAWS[name]
        rows = key_rows(law.Tuning, f"law.{name}")
        summary = (law.__doc__ or "").strip().split("\n")[0]
        lines += [f"### `{name}`", "", summary, ""]
        lines += [*_table(rows), ""] if rows else ["No keys of its own.", ""]
    lines += [
        "## The driller's status (`stickslip/operator/status`, OPC UA, the web HMI)",
        "",
        _doc(Status),
        "",
        *_table(key_rows(Status, "") + key_rows(OperatorCounts, "operator")),
        "",
        "## The alarms",
        "",
        "| alarm | severity | what the driller reads |",
        "|---|---|---|",
        *(f"| `{a.name}` | {a.severity} | {a.message} |" for a in ALARMS.values()),
        "",
        "## A well (`--well FILE`, `[scenario] well`, `[law] well`)",
        "",
        "Every key is required (copy `rigkit/default_well.toml`, the paper's table).",
        "",
        *_table(_well_rows()),
        "",
        "## Scenarios",
        "",
        f"A scenario TOML holds plant sections ({', '.join(f'`[{s}]`' for s in PLANT_SECTIONS)}),",
        f"controller sections ({', '.join(f'`[{s}]`' for s in CONTROLLER_SECTIONS)}) with the",
        "keys above, `[loop]` with `rate_hz`, `mode` (`lockstep` or `realtime`) and the plant's",
        "`max_step_s`, `[[operator]]` actions, `[[formation]]` changes and `[expect]`: what the",
        "run must show. Run one with `stickslip hil run --scenario NAME_OR_FILE` or offline with",
        "`stickslip simulate --scenario NAME_OR_FILE`; `deploy/config/schema/scenario.schema.json`",
        "is its schema.",
        "",
        "### [[operator]] (a driller's action)",
        "",
        *_table(key_rows(OperatorAction, "operator")),
        "",
        "### [[formation]] (a change of the rock under the bit; the controller is not told)",
        "",
        *_table(key_rows(FormationChange, "formation")),
        "",
        "### [expect]",
        "",
        _doc(Expectation),
        "",
        *_table(key_rows(Expectation, "expect")),
        "",
        "| scenario | what it shows |",
        "|---|---|",
    ]
    lines += [f"| `{name}` | {text} |" for name, text in scenario_catalogue()]
    return "\n".join(lines) + "\n"


def well_schema() -> dict[str, Any]:
    from dataclasses import fields

    from rigkit.settings.declare import spec_of
    from rigkit.settings.describe import SCHEMA_DIALECT, value_schema
    from rigkit.well import NUMERIC_FIELDS, OPTIONAL_FIELDS, TOML_KEY

    sections: dict[str, dict[str, Any]] = {}
    for f in fields(Well):
        section, key = f.metadata[TOML_KEY]
        table = sections.setdefault(
            section,
            {"type": "object", "properties": {}, "required": [], "additionalProperties": False},
        )
        numeric = f.name in NUMERIC_FIELDS
        table["properties"][key] = value_schema(float if numeric else str, spec_of(f))
        if f.name not in OPTIONAL_FIELDS:
            table["required"].append(key)
    return {
        "$schema": SCHEMA_DIALECT,
        "title": "A well (stickslip)",
        "type": "object",
        "properties": sections,
        "required": list(sections),
        "additionalProperties": False,
    }


def scenario_schema() -> dict[str, Any]:
    from hil.scenarios.scenario import scenario_schema as build

    return build()


def schemas() -> dict[str, dict[str, Any]]:
    """Each published schema by file name."""
    out = {
        f"{name}.schema.json": config_schema(config, f"{title.split(' (')[0]} config (stickslip)")
        for name, title, config in CONFIGS
    }
    out["well.schema.json"] = well_schema()
    out["scenario.schema.json"] = scenario_schema()
    return out


def schema_text(schema: dict[str, Any]) -> str:
    return json.dumps(schema, indent=2, sort_keys=False) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil.reference", description=__doc__)
    parser.add_argument("--stdout", action="store_true", help="print the reference only")
    args = parser.parse_args(argv)
    if args.stdout:
        sys.stdout.write(reference())
        return 0
    REFERENCE.write_text(reference())
    SCHEMA_FOLDER.mkdir(parents=True, exist_ok=True)
    for name, schema in schemas().items():
        (SCHEMA_FOLDER / name).write_text(schema_text(schema))
    return 0


if __name__ == "__main__":
    sys.exit(main())
