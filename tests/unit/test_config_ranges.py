"""Every bounded setting of both services has its range checked at load: a value far
outside any physical range is refused with an error naming the key, before anything runs."""

from __future__ import annotations

import dataclasses
import re
import typing

import pytest

from controller.config import ControllerConfig
from plant_emulator.config import PlantConfig
from rigkit.settings import SettingsError, from_mapping, spec_of
from rigkit.settings.describe import walk


def _bounded_keys(root):
    for section, cls in walk(root):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            spec = spec_of(f)
            if spec is None:
                continue
            if (hints[f.name] in (int, float) and spec.bounded) or (
                hints[f.name] == list[int] and spec.items is not None
            ):
                yield f"{section}.{f.name}", hints[f.name]


def _nested(key, value):
    *path, name = key.split(".")
    data = {name: value}
    for part in reversed(path):
        data = {part: data}
    return data


CASES = [
    (root, key, value)
    for root in (ControllerConfig, PlantConfig)
    for key, hint in _bounded_keys(root)
    for value in (
        (1e300, -1e300) if hint is float else (2**62, -(2**62)) if hint is int else ([2**62],)
    )
]


def test_every_table_is_walked_link_and_law_tables_too():
    keys = {key for root in (ControllerConfig, PlantConfig) for key, _ in _bounded_keys(root)}
    for key in ("can.reconnect_interval_s", "law.product.bandwidth", "loop.cpu_affinity"):
        assert key in keys


@pytest.mark.parametrize(
    "root, key, value", CASES, ids=[f"{r.__name__}-{k}-{v}" for r, k, v in CASES]
)
def test_a_value_outside_any_physical_range_is_refused_naming_the_key(root, key, value):
    with pytest.raises(SettingsError, match=re.escape(key)):
        from_mapping(root, _nested(key, value))
