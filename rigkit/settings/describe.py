"""The declarations described for people and editors: reference rows and JSON Schemas.

Everything here reads the declarations (:mod:`.declare`) and nothing else: the key
reference (``docs/reference.md``), the JSON Schema of each config file
(``deploy/config/schema/*.schema.json``, for an editor that validates TOML) and the services'
``--keys`` listing.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from rigkit.settings.declare import Spec, is_settings, optional_of, spec_of, type_hints

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


@dataclass(frozen=True)
class KeyRow:
    """One key as the reference shows it."""

    key: str
    type: str
    default: Any
    unit: str
    range: str
    help: str


def _default(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _type_name(annotation: Any) -> str:
    inner = optional_of(annotation)
    if inner is not None:
        return f"{_type_name(inner)} (optional)"
    if typing.get_origin(annotation) is list:
        (item,) = typing.get_args(annotation)
        return f"list of {_type_name(item)}"
    if typing.get_origin(annotation) is dict:
        key, item = typing.get_args(annotation)
        return "table" if item is Any else f"table of {_type_name(key)} to {_type_name(item)}"
    return getattr(annotation, "__name__", str(annotation)).replace("typing.", "")


def _range_text(spec: Spec) -> str:
    allowed = spec.allowed()
    if allowed is not None:
        return " | ".join(f"`{v}`" for v in allowed)
    text = spec.range_text()
    if not text and spec.items is not None and spec.items.bounded:
        return f"each {spec.items.range_text()}"
    return text


def sections(config: type) -> list[tuple[str, type]]:
    """The tables of a config class: its fields that are settings classes."""
    hints = type_hints(config)
    return [
        (f.name, hints[f.name]) for f in dataclasses.fields(config) if is_settings(hints[f.name])
    ]


def key_rows(cls: type, prefix: str) -> list[KeyRow]:
    """Every declared scalar or list key of one table (nested tables left out)."""
    hints = type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        if spec is None or is_settings(hints[f.name]):
            continue
        rows.append(
            KeyRow(
                f"{prefix}.{f.name}" if prefix else f.name,
                _type_name(hints[f.name]),
                _default(f),
                spec.unit,
                _range_text(spec),
                spec.help,
            )
        )
    return rows


def walk(config: type, prefix: str = "", tables: bool = True) -> Iterator[tuple[str, type]]:
    """Every table of ``config``, nested ones too (``zenoh.tls``), as (key, class); with
    ``tables``, the sub-tables by registry too (``law.product``)."""
    for name, cls in sections(config):
        key = f"{prefix}.{name}" if prefix else name
        yield key, cls
        yield from walk(cls, key, tables)
    registry = getattr(config, "table_classes", None)
    if tables and registry is not None:
        for name, cls in registry().items():
            key = f"{prefix}.{name}" if prefix else name
            yield key, cls
            yield from walk(cls, key, tables)


def _number_schema(spec: Spec | None, kind: str) -> dict[str, Any]:
    out: dict[str, Any] = {"type": kind}
    if spec is not None:
        for name, bound in (
            ("minimum", spec.ge),
            ("exclusiveMinimum", spec.gt),
            ("maximum", spec.le),
            ("exclusiveMaximum", spec.lt),
        ):
            if bound is not None:
                out[name] = bound
    return out


def value_schema(annotation: Any, spec: Spec | None) -> dict[str, Any]:
    """The schema of one value of type ``annotation`` under ``spec``."""
    inner = optional_of(annotation)
    if inner is not None:
        return value_schema(inner, spec)
    if annotation is bool:
        out: dict[str, Any] = {"type": "boolean"}
    elif annotation is int:
        out = _number_schema(spec, "integer")
    elif annotation is float:
        out = _number_schema(spec, "number")
    elif annotation is str:
        out = {"type": "string"}
    elif typing.get_origin(annotation) is list:
        (item,) = typing.get_args(annotation)
        items = spec.items if spec is not None else None
        out = {"type": "array", "items": value_schema(item, items)}
    elif typing.get_origin(annotation) is dict:
        _, item = typing.get_args(annotation)
        out = {"type": "object", "additionalProperties": value_schema(item, None)}
    elif dataclasses.is_dataclass(annotation):
        out = table_schema(annotation)  # type: ignore[arg-type]
    else:
        out = {}
    if spec is not None:
        allowed = spec.allowed()
        if allowed is not None:
            out["enum"] = list(allowed)
        if spec.help:
            out["description"] = f"{spec.help} [{spec.unit}]" if spec.unit else spec.help
    return out


def table_schema(cls: type, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """A table's schema: its declared keys (and ``extra`` properties), nothing else."""
    hints = type_hints(cls)
    properties: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        spec = spec_of(f)
        annotation = hints[f.name]
        if spec is None and not dataclasses.is_dataclass(annotation):
            continue
        schema = value_schema(annotation, spec)
        default = _default(f)
        if default is not None and not dataclasses.is_dataclass(default):
            schema["default"] = default
        properties[f.name] = schema
    tables = getattr(cls, "table_classes", None)
    if tables is not None:  # sub-tables by registry, e.g. [law.NAME]
        properties.update({name: table_schema(table) for name, table in tables().items()})
    properties.update(extra or {})
    out: dict[str, Any] = {"type": "object", "properties": properties}
    doc = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
    if doc and not doc.startswith(cls.__name__ + "("):
        out["description"] = doc
    out["additionalProperties"] = False
    return out


def config_schema(cls: type, title: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON Schema of a whole config file of class ``cls``."""
    return {"$schema": SCHEMA_DIALECT, "title": title, **table_schema(cls, extra)}
