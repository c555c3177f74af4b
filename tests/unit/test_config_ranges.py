"""Every numeric setting of both services has a range checked at load: a value far outside
any physical range is refused with an error naming the key, before anything runs."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from controller.config import ControllerConfig
from plant_emulator.config import PlantConfig
from rigkit.settings import SettingsError, from_mapping


def _numeric_keys(cls, prefix=""):
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            yield from _numeric_keys(hint, f"{prefix}{f.name}.")
        elif hint in (int, float) or hint == list[int]:
            yield f"{prefix}{f.name}", hint


CASES = [
    (root, key, value)
    for root in (ControllerConfig, PlantConfig)
    for key, hint in _numeric_keys(root)
    for value in (
        (1e300, -1e300) if hint is float else (2**62, -(2**62)) if hint is int else ([2**62],)
    )
]


@pytest.mark.parametrize(
    "root, key, value", CASES, ids=[f"{r.__name__}-{k}-{v}" for r, k, v in CASES]
)
def test_a_value_outside_any_physical_range_is_refused_naming_the_key(root, key, value):
    section, name = key.split(".")
    with pytest.raises(SettingsError, match=rf"{section}\.{name}"):
        from_mapping(root, {section: {name: value}})
