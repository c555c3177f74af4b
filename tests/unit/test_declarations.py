"""Every contract is declared once: each key of each config and well file says its range,
unit and meaning, and the reference and JSON Schemas published are what the code declares."""

from __future__ import annotations

import dataclasses
import json
import tomllib
import typing
from pathlib import Path

import jsonschema
import pytest

from controller.config import ControllerConfig
from controller.laws import LAWS
from hil.reference import REFERENCE, SCHEMA_FOLDER, reference, schema_text, schemas
from plant_emulator.config import PlantConfig
from rigkit.router.service import RouterConfig
from rigkit.settings import Settings, SettingsError, from_mapping, setting, spec_of
from rigkit.settings.describe import walk

REPO = Path(__file__).resolve().parents[2]
CONFIGS = (ControllerConfig, PlantConfig, RouterConfig)


def _tables():
    for config in CONFIGS:
        yield from walk(config)
    for name, law in LAWS.items():
        yield f"law.{name}", law.Tuning


def test_the_reference_and_the_schemas_are_what_the_code_declares():
    assert REFERENCE.read_text() == reference()
    published = {p.name for p in SCHEMA_FOLDER.glob("*.schema.json")}
    assert published == set(schemas())
    for name, schema in schemas().items():
        assert (SCHEMA_FOLDER / name).read_text() == schema_text(schema), name


def test_every_key_is_declared_with_its_meaning_and_every_number_with_its_range():
    undeclared, unbounded = [], []
    for key, cls in _tables():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]) or f.name == getattr(cls, "TABLES", None):
                continue
            spec = spec_of(f)
            if spec is None or not spec.help:
                undeclared.append(f"{key}.{f.name}")
            elif (
                hints[f.name] in (int, float)
                and not spec.bounded
                and cls.__name__
                not in (
                    "PaperTuning",
                    "PaperPiTuning",
                )
            ):
                unbounded.append(f"{key}.{f.name}")
    assert undeclared == []
    assert unbounded == []


def test_every_table_has_its_section_name():
    for key, cls in _tables():
        assert issubclass(cls, Settings), key
        assert key == cls.SECTION, (key, cls.SECTION)


@pytest.mark.parametrize("path", sorted((REPO / "deploy" / "config").glob("*.toml")), ids=str)
def test_the_example_configs_validate_against_their_published_schema(path):
    first = path.read_text().splitlines()[0]
    assert first.startswith("#:schema ./schema/")
    schema = json.loads((path.parent / first.split()[1]).read_text())
    jsonschema.validate(tomllib.loads(path.read_text()), schema)


def test_the_schema_refuses_what_the_loader_refuses():
    schema = schemas()["controller.schema.json"]
    for bad in (
        {"law": {"setpoint": 400.0}},
        {"law": {"mode": "fastest"}},
        {"law": {"product": {"bandwidth": -1.0}}},
        {"safety": {"max_sped": 10.0}},
        {"loop": {"cpu_affinity": [5000]}},
    ):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)
        with pytest.raises(SettingsError):
            from_mapping(ControllerConfig, bad)


def test_a_declaration_checks_values_given_in_code_too():
    @dataclasses.dataclass(frozen=True)
    class Example(Settings):
        SECTION = "example"
        rate_hz: float = setting(10.0, unit="Hz", gt=0.0, le=100.0, help="how often")
        mode: str = setting("a", choices=("a", "b"), help="which")

    assert Example(rate_hz=5).rate_hz == 5.0  # an int given for a float is the float
    with pytest.raises(SettingsError, match=r"example\.rate_hz: must lie in \(0, 100\], got 0"):
        Example(rate_hz=0)
    with pytest.raises(SettingsError, match=r"example\.rate_hz: must be finite"):
        Example(rate_hz=float("nan"))
    with pytest.raises(SettingsError, match=r"example\.mode: one of \('a', 'b'\), got 'c'"):
        Example(mode="c")
    with pytest.raises(SettingsError, match=r"example\.rate_hz: expected a number"):
        from_mapping(Example, {"rate_hz": "fast"}, "example")


def test_a_tuning_key_in_the_law_table_names_the_table_it_belongs_in():
    with pytest.raises(SettingsError, match=r"law\.bandwidth: .*\[law\.product\] bandwidth"):
        from_mapping(ControllerConfig, {"law": {"bandwidth": 0.5}})
    config = from_mapping(
        ControllerConfig,
        {"law": {"mode": "paper", "product": {"bandwidth": 0.5}, "paper": {"k0": -0.1}}},
    )
    assert config.law.tuning.k0 == -0.1
    assert config.law.tuning_of("product").bandwidth == 0.5
    with pytest.raises(SettingsError, match=r"unknown setting law\.fastest \(valid: .*product"):
        from_mapping(ControllerConfig, {"law": {"fastest": {"x": 1}}})


def test_every_builtin_scenario_validates_against_the_scenario_schema():
    from hil.scenarios.library import builtin_folder

    schema = json.loads((SCHEMA_FOLDER / "scenario.schema.json").read_text())
    files = sorted(builtin_folder().glob("*.toml"))
    assert len(files) > 20
    for path in files:
        jsonschema.validate(tomllib.loads(path.read_text()), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"expect": {"stick_slips": True}}, schema)
