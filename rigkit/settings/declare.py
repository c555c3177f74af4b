"""Settings declared once: each field says its range, unit and meaning beside its default.

A settings class is a frozen dataclass deriving from :class:`Settings`, with its table's
name in ``SECTION`` and each field made by :func:`setting`::

    @dataclass(frozen=True)
    class StatusSettings(Settings):
        SECTION = "status"
        window_s: float = setting(10.0, unit="s", ge=0.5, le=600.0, help="the SSI's window")

From the declaration, and nothing else: construction checks every field (type, finite,
range, choices), whether the values come from a TOML file (:mod:`.loader`) or from code;
``docs/reference.md``, the published JSON Schemas and the services' ``--keys`` are
generated (:mod:`.describe`).  Rules that tie two fields together live in the class's
:meth:`Settings.validate`, which runs after the fields are checked and names the key it
refuses.

Why a small vocabulary of our own rather than pydantic or msgspec: the settings are
frozen stdlib dataclasses that the hot paths (the control loop, the compiled studies)
read as plain attributes; dataclass field metadata holds the declaration without a new
dependency in the runtime services, and a few dozen lines check it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

from rigkit.settings.errors import SettingsError

SPEC = "spec"  # the field-metadata key of a declaration


@dataclass(frozen=True)
class Spec:
    """What a field may hold: ``ge``/``gt`` and ``le``/``lt`` bounds (inclusive/exclusive),
    ``choices`` (a tuple, or a function giving one, for registries), ``items`` (the
    declaration of each item of a list), its ``unit`` and its meaning (``help``)."""

    help: str = ""
    unit: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[Any, ...] | Callable[[], Iterable[Any]] | None = None
    items: Spec | None = None

    def allowed(self) -> tuple[Any, ...] | None:
        if self.choices is None:
            return None
        return tuple(self.choices() if callable(self.choices) else self.choices)

    @property
    def bounded(self) -> bool:
        return any(b is not None for b in (self.ge, self.gt, self.le, self.lt))

    def range_text(self) -> str:
        """``[lo, hi]``, ``(lo, hi]``, ``>= lo``, ... or "" when unbounded."""
        lo = self.ge if self.ge is not None else self.gt
        hi = self.le if self.le is not None else self.lt
        if lo is not None and hi is not None:
            left = "[" if self.ge is not None else "("
            right = "]" if self.le is not None else ")"
            return f"{left}{_num(lo)}, {_num(hi)}{right}"
        if lo is not None:
            return f"{'>=' if self.ge is not None else '>'} {_num(lo)}"
        if hi is not None:
            return f"{'<=' if self.le is not None else '<'} {_num(hi)}"
        return ""

    def inside(self, value: float) -> bool:
        return (
            math.isfinite(value)
            and (self.ge is None or value >= self.ge)
            and (self.gt is None or value > self.gt)
            and (self.le is None or value <= self.le)
            and (self.lt is None or value < self.lt)
        )

    def check(self, name: str, value: Any) -> None:
        """Raise :class:`SettingsError` naming ``name`` if ``value`` breaks the declaration."""
        allowed = self.allowed()
        if allowed is not None and value not in allowed:
            raise SettingsError(f"{name}: one of {allowed}, got {value!r}")
        if self.bounded:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise SettingsError(f"{name}: expected a number, got {value!r}")
            if not self.inside(value):
                text = self.range_text()
                verb = "must lie in" if "," in text else "must be"
                raise SettingsError(f"{name}: {verb} {text}, got {value!r}")
        if self.items is not None and isinstance(value, list):
            for i, item in enumerate(value):
                self.items.check(f"{name}[{i}]", item)


def _num(x: float) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def setting(
    default: Any = dataclasses.MISSING,
    *,
    help: str,
    unit: str = "",
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: tuple[Any, ...] | Callable[[], Iterable[Any]] | None = None,
    items: Spec | None = None,
    factory: Callable[[], Any] | None = None,
) -> Any:
    """A declared dataclass field (``factory`` for a mutable default)."""
    spec = Spec(help, unit, ge, gt, le, lt, choices, items)
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata={SPEC: spec})
    return dataclasses.field(default=default, metadata={SPEC: spec})


def spec_of(f: dataclasses.Field[Any]) -> Spec | None:
    spec = f.metadata.get(SPEC)
    return spec if isinstance(spec, Spec) else None


@functools.cache
def type_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def is_settings(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, Settings)


def optional_of(annotation: Any) -> Any | None:
    """``X`` for ``X | None``, else None."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return None


class Settings:
    """The base of a settings table: checks every declared field at construction, then
    runs :meth:`validate` (the rules that tie fields together)."""

    SECTION: ClassVar[str] = ""

    def __post_init__(self) -> None:
        check_declared(self)
        self.validate()

    def validate(self) -> None:
        """Cross-field rules; raise :class:`SettingsError` naming the key refused."""

    def key(self, name: str) -> str:
        """``section.name``, as errors and the reference name a key."""
        return f"{self.SECTION}.{name}" if self.SECTION else name


def check_declared(obj: Settings) -> None:
    """Every declared field of ``obj`` within its declaration; ints given for float
    fields become floats."""
    hints = type_hints(type(obj))  # type: ignore[arg-type]
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        spec = spec_of(f)
        value = getattr(obj, f.name)
        annotation = optional_of(hints[f.name]) or hints[f.name]
        if annotation is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
            object.__setattr__(obj, f.name, value)
        if spec is None or (value is None and optional_of(hints[f.name]) is not None):
            continue
        if annotation is float and (isinstance(value, bool) or not isinstance(value, float)):
            raise SettingsError(f"{obj.key(f.name)}: expected a number, got {value!r}")
        if annotation is float and not math.isfinite(value):
            raise SettingsError(f"{obj.key(f.name)}: must be finite, got {value!r}")
        spec.check(obj.key(f.name), value)
