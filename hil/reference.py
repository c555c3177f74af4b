"""The key reference (``docs/reference.md``), generated from the code so it cannot drift.

Every key of both services' configs and of every law's tuning, with its type, default,
unit (from its name, the project's convention: ``_s`` seconds, ``_rad_s`` rad/s, ...),
range (read off the range checks themselves, run on the defaults) and the comment beside
its field; then the scenario sections and the built-in scenarios.  Regenerate with
``python -m hil.reference > docs/reference.md``; a test holds the file equal to it.
"""

from __future__ import annotations

import dataclasses
import inspect
import re
import sys
import typing
from typing import Any

from controller.config import ControllerConfig
from controller.laws import LAWS
from plant_emulator.config import PlantConfig
from rigkit.settings import recorded_ranges

UNIT_SUFFIXES = (
    ("_rad_s2", "rad/s^2"),
    ("_rad_s", "rad/s"),
    ("_n_m_s", "N m s"),
    ("_n_m", "N m"),
    ("_kg_m2", "kg m^2"),
    ("_ppm", "ppm"),
    ("_hz", "Hz"),
    ("_ms", "ms"),
    ("_minutes", "min"),
    ("_hours", "h"),
    ("_bytes", "bytes"),
    ("_ns", "ns"),
    ("_s", "s"),
)
NAMED_UNITS = {
    "omega0": "rad/s",
    "setpoint": "rad/s",
    "min_speed": "rad/s",
    "max_speed": "rad/s",
    "max_acceleration": "rad/s^2",
    "fallback_speed": "rad/s",
    "safe_speed": "rad/s",
    "disturbance": "rad/s^2",
    "tau": "s",
    "impedance": "N m s",
    "bit_speed_min": "rad/s",
    "bit_speed_max": "rad/s",
    "stick_threshold": "rad/s",
}
_COMMENT = re.compile(r"^\s+(\w+)\s*:[^=#]*(?:=[^#]*)?#\s*(.+)$")


def unit_of(key: str) -> str:
    if key in NAMED_UNITS:
        return NAMED_UNITS[key]
    for suffix, unit in UNIT_SUFFIXES:
        if key.endswith(suffix):
            return unit
    return ""


def _comments(cls: type) -> dict[str, str]:
    """The comment beside each field in the class's source."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            source = inspect.getsource(klass)
        except (OSError, TypeError):
            continue
        for line in source.splitlines():
            match = _COMMENT.match(line)
            if match:
                out[match.group(1)] = match.group(2).strip()
    return out


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _shown(value: Any) -> str:
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    return f"`{value!r}`"


def _rows(cls: type, prefix: str, ranges: dict[str, str]) -> list[tuple[str, ...]]:
    hints = typing.get_type_hints(cls)
    comments = _comments(cls)
    open_field = getattr(cls, "OPEN_FIELD", None)
    rows: list[tuple[str, ...]] = []
    for f in dataclasses.fields(cls):
        if f.name == open_field or f.name.startswith("_"):
            continue
        kind = hints[f.name]
        if dataclasses.is_dataclass(kind):
            continue
        key = f"{prefix}.{f.name}"
        type_name = getattr(kind, "__name__", str(kind)).replace("typing.", "")
        rows.append(
            (
                f"`{key}`",
                type_name,
                _shown(_default(f)),
                unit_of(f.name),
                ranges.get(key, ""),
                comments.get(f.name, ""),
            )
        )
    return rows


def _sections(config: type) -> list[tuple[str, type]]:
    hints = typing.get_type_hints(config)
    return [
        (f.name, hints[f.name])
        for f in dataclasses.fields(config)
        if dataclasses.is_dataclass(hints[f.name])
    ]


def _table(rows: list[tuple[str, ...]]) -> list[str]:
    head = ["| key | type | default | unit | range | meaning |", "|---|---|---|---|---|---|"]
    return head + [
        "| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows
    ]


def _config_lines(title: str, config: type, ranges: dict[str, str]) -> list[str]:
    lines = [f"## {title}", ""]
    for name, cls in _sections(config):
        lines += [f"### [{name}]", ""]
        doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        if doc and not doc.startswith(cls.__name__ + "("):
            lines += [doc, ""]
        lines += [*_table(_rows(cls, name, ranges)), ""]
    return lines


def reference() -> str:
    from hil.scenarios.library import scenario_catalogue
    from hil.scenarios.scenario import CONTROLLER_SECTIONS, PLANT_SECTIONS

    with recorded_ranges() as ranges:
        ControllerConfig()
        PlantConfig()
        for law in LAWS.values():
            law.Tuning()
    lines = [
        "# Key reference",
        "",
        "Generated from the code by `python -m hil.reference` (a test holds this file equal",
        "to it). Every value is SI unless its unit says otherwise. A key outside its range, or",
        "an unknown key, is a config error naming the key (exit 2). Ranges that depend on",
        "other keys are checked too, and stated in the error.",
        "",
        "Contents: the controller config, the plant config, each law's tuning (in `[law]`),",
        "the scenario sections and the built-in scenarios.",
        "",
        *_config_lines(
            "Controller (`stickslip-controller --config FILE`)", ControllerConfig, ranges
        ),
        *_config_lines("Plant emulator (`stickslip-plant --config FILE`)", PlantConfig, ranges),
        "## Law tuning (`[law]`, the keys of `law.mode`)",
        "",
    ]
    for name in sorted(LAWS):
        law = LAWS[name]
        rows = _rows(law.Tuning, "law", ranges)
        summary = (law.__doc__ or "").strip().split("\n")[0]
        lines += [f"### `{name}`", "", summary, ""]
        lines += [*_table(rows), ""] if rows else ["No keys of its own.", ""]
    lines += [
        "## Scenarios",
        "",
        f"A scenario TOML holds plant sections ({', '.join(f'`[{s}]`' for s in PLANT_SECTIONS)}),",
        f"controller sections ({', '.join(f'`[{s}]`' for s in CONTROLLER_SECTIONS)}) with the",
        "keys above, and `[loop]` with `rate_hz` and `mode` (`lockstep` or `realtime`). Run one",
        "with `stickslip hil run --scenario NAME_OR_FILE` or offline with",
        "`stickslip simulate --scenario NAME_OR_FILE`.",
        "",
        "| scenario | what it shows |",
        "|---|---|",
    ]
    lines += [f"| `{name}` | {text} |" for name, text in scenario_catalogue()]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(reference())
