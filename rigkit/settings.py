"""Frozen-dataclass settings from TOML, validated at start-up with errors naming the key.

Precedence, written once: built-in defaults < the TOML file < command-line overrides
(``section.key=value``).  Unknown sections or keys are errors that list the valid keys (a
typo must not pass silently), except in a dataclass that names an ``OPEN_FIELD``: the keys
it does not know go there as a mapping, for it to check (a law's own tuning).  Values are
type-checked against the dataclass annotations; each dataclass
validates its ranges in ``__post_init__`` and raises :class:`SettingsError`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import tomllib
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TypeVar

S = TypeVar("S")

# bounds beyond which no setting of a drilling rig is physical
MAX_SPEED_RAD_S = 300.0  # about 2900 rpm: above any top drive and any bit
MAX_DURATION_S = 1e7  # about 116 days of running
MAX_TAU_S = 60.0  # the torsional wave's travel time along some 200 km of pipe
MAX_CPU = 1023
MAX_ACCELERATION = 10_000.0  # rad/s^2: 300 rad/s in 30 ms
SEED_RANGE = (0, 2**32 - 1)


class SettingsError(ValueError):
    """Bad configuration; the message names the key."""


def _coerce(value: Any, annotation: Any, name: str) -> Any:
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SettingsError(f"{name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise SettingsError(f"{name}: must be finite, got {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(f"{name}: expected an integer, got {value!r}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise SettingsError(f"{name}: expected true or false, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise SettingsError(f"{name}: expected a string, got {value!r}")
        return value
    origin = typing.get_origin(annotation)
    if origin is list:
        (item,) = typing.get_args(annotation)
        if not isinstance(value, list):
            raise SettingsError(f"{name}: expected a list, got {value!r}")
        return [_coerce(v, item, f"{name}[{i}]") for i, v in enumerate(value)]
    if origin in (typing.Union, __import__("types").UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, args[0], name)
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, dict):
            raise SettingsError(f"{name}: expected a table")
        return from_mapping(annotation, value, name)  # type: ignore[arg-type]
    raise SettingsError(f"{name}: unsupported setting type {annotation!r}")


def from_mapping(cls: type[S], data: dict[str, Any], prefix: str = "") -> S:
    """Build ``cls`` from a mapping, defaults filling what is absent."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    presets: dict[str, dict[str, Any]] | None = getattr(cls, "PRESETS", None)
    if presets is not None:  # a named preset gives defaults, the table's own keys win
        key = getattr(cls, "PRESET_FIELD", "profile")
        name = data.get(key, getattr(cls, key))
        if name not in presets:
            where = f"{prefix}.{key}" if prefix else key
            raise SettingsError(f"{where}: one of {tuple(presets)}, got {name!r}")
        data = {**presets[name], **data}
    open_field = getattr(cls, "OPEN_FIELD", None)
    rest = {k: v for k, v in data.items() if k not in known}
    if rest and open_field is None:
        key = next(iter(rest))
        raise SettingsError(
            f"unknown setting {prefix + '.' if prefix else ''}{key} "
            f"(valid: {', '.join(sorted(known))})"
        )
    kwargs: dict[str, Any] = {open_field: rest} if open_field else {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name == open_field:
            continue
        if f.name in data:
            name = f"{prefix}.{f.name}" if prefix else f.name
            kwargs[f.name] = _coerce(data[f.name], hints[f.name], name)
    try:
        return cls(**kwargs)
    except SettingsError as exc:
        raise SettingsError(f"{prefix}: {exc}" if prefix else str(exc)) from None
    except TypeError as exc:
        raise SettingsError(f"{prefix or cls.__name__}: {exc}") from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b=value`` with a TOML value (strings may be bare)."""
    if "=" not in text:
        raise SettingsError(f"override {text!r}: expected section.key=value")
    path, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return path.strip().split("."), value


def load_settings(cls: type[S], path: str | Path | None, overrides: list[str] | None = None) -> S:
    data: dict[str, Any] = {}
    if path is not None:
        try:
            data = tomllib.loads(Path(path).read_text())
        except OSError as exc:
            raise SettingsError(f"{path}: cannot read: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise SettingsError(f"{path}: not a TOML file (not UTF-8 text)") from None
        except tomllib.TOMLDecodeError as exc:
            raise SettingsError(f"{path}: not valid TOML: {exc}") from None
    for text in overrides or []:
        keys, value = parse_override(text)
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise SettingsError(f"override {text!r}: {k} is not a table")
        node[keys[-1]] = value
    return from_mapping(cls, data)


def unwritable(path: Path) -> str | None:
    """Why a file could not be written at ``path`` (its folder missing or read-only, the
    path a folder, the file read-only), or None: checked before a run, so that nothing
    runs for hours and then loses what it was to write, and nothing is created."""
    folder = path.parent
    if not folder.is_dir():
        return f"no such folder {str(folder)!r}"
    if path.is_dir():
        return "is a folder"
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        return "not writable"
    return None


def require(condition: bool, message: str) -> None:
    if not condition:
        raise SettingsError(message)


# the ranges checked while it is a dict: the key reference reads them off the checks
_checked_ranges: dict[str, str] | None = None


@contextlib.contextmanager
def recorded_ranges() -> Iterator[dict[str, str]]:
    """Within the block, every range check records its key's range (``[lo, hi]``)."""
    global _checked_ranges
    _checked_ranges = {}
    try:
        yield _checked_ranges
    finally:
        _checked_ranges = None


def require_in(name: str, value: float, lo: float, hi: float, lo_open: bool = False) -> None:
    """``value`` finite and in [lo, hi] ((lo, hi] with ``lo_open``), else an error naming
    ``name`` and the bound."""
    inside = math.isfinite(value) and (lo < value if lo_open else lo <= value) and value <= hi
    left = "(" if lo_open else "["
    if _checked_ranges is not None:
        _checked_ranges[name] = f"{left}{lo:g}, {hi:g}]"
    require(inside, f"{name}: must lie in {left}{lo:g}, {hi:g}], got {value!r}")


def require_int_in(name: str, value: int, lo: int, hi: int) -> None:
    """``value`` an integer in [lo, hi], else an error naming ``name``."""
    if _checked_ranges is not None:
        _checked_ranges[name] = f"[{lo}, {hi}]"
    require(lo <= value <= hi, f"{name}: must lie in [{lo}, {hi}], got {value!r}")


def require_cpus(name: str, cpus: list[int]) -> None:
    for cpu in cpus:
        require_int_in(f"{name}[]", cpu, 0, MAX_CPU)
