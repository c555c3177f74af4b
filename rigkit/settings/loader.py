"""Declared settings from TOML, validated at start-up with errors naming the key.

Precedence, written once: built-in defaults < the TOML file < command-line overrides
(``section.key=value``).  Unknown sections or keys are errors that list the valid keys (a
typo must not pass silently), except the sub-tables of a class that names a ``TABLES``
field: its tables it does not know as fields go there as a mapping, for it to check (the
laws' own tuning tables, ``[law.NAME]``).  Values are type-checked against the dataclass
annotations here; ranges, choices and cross-field rules are checked by the classes
themselves at construction (:mod:`.declare`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import typing
from pathlib import Path
from typing import Any, TypeVar

from rigkit.settings.errors import SettingsError

S = TypeVar("S")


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
    if annotation is Any:
        return value
    if origin is list:
        (item,) = typing.get_args(annotation)
        if not isinstance(value, list):
            raise SettingsError(f"{name}: expected a list, got {value!r}")
        if dataclasses.is_dataclass(item):  # [[name]] tables, counted from 1 as written
            return [_coerce(v, item, f"{name}[{i + 1}]") for i, v in enumerate(value)]
        return [_coerce(v, item, f"{name}[{i}]") for i, v in enumerate(value)]
    if origin in (typing.Union, __import__("types").UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, args[0], name)
    if origin is dict:
        if not isinstance(value, dict):
            raise SettingsError(f"{name}: expected a table, got {value!r}")
        _, item = typing.get_args(annotation) or (str, Any)
        return {k: _coerce(v, item, f"{name}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, dict):
            raise SettingsError(f"{name}: expected a table, got {value!r}")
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
        if not isinstance(name, str) or name not in presets:
            where = f"{prefix}.{key}" if prefix else key
            raise SettingsError(f"{where}: one of {tuple(presets)}, got {name!r}")
        data = {**presets[name], **data}
    tables_field = getattr(cls, "TABLES", None)
    rest = {k: v for k, v in data.items() if k not in known}
    for key, value in rest.items():
        if tables_field is None or not isinstance(value, dict):
            where = f"{prefix}.{key}" if prefix else key
            hint = getattr(cls, "unknown_key_hint", lambda k: None)(key)
            raise SettingsError(
                hint or f"unknown setting {where} (valid: {', '.join(sorted(known))})"
            )
    kwargs: dict[str, Any] = {tables_field: rest} if tables_field else {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name == tables_field:
            continue
        if f.name in data:
            name = f"{prefix}.{f.name}" if prefix else f.name
            kwargs[f.name] = _coerce(data[f.name], hints[f.name], name)
    try:
        return cls(**kwargs)
    except SettingsError as exc:
        text, section = str(exc), getattr(cls, "SECTION", "")
        if prefix and section and text.startswith(f"{section}.") and prefix != section:
            raise SettingsError(prefix + text[len(section) :]) from None  # formation[2].at_s
        if prefix and (text.startswith(f"{prefix}.") or text.startswith(f"{prefix}:")):
            raise SettingsError(text) from None
        raise SettingsError(f"{prefix}: {text}" if prefix else text) from None
    except TypeError as exc:
        raise SettingsError(f"{prefix or cls.__name__}: {exc}") from None


def tables_from(
    raw: dict[str, Any], classes: dict[str, type], prefix: str, valid: list[str]
) -> dict[str, Any]:
    """Sub-tables named by a registry (``[law.product]``, ``[can]``): each checked against
    its class, one not in ``classes`` refused naming the valid keys of the table."""
    out = {}
    for name, value in raw.items():
        cls = classes.get(name)
        if cls is None:
            known = ", ".join(sorted({*valid, *classes}))
            raise SettingsError(f"unknown setting {prefix}{name} (valid: {known})")
        if not isinstance(value, cls):
            if not isinstance(value, dict):
                raise SettingsError(f"{prefix}{name}: expected a table, got {value!r}")
            value = from_mapping(cls, value, f"{prefix}{name}")
        out[name] = value
    return out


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
    """A cross-field rule: ``message`` names the key it refuses."""
    if not condition:
        raise SettingsError(message)
