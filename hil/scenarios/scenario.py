"""HIL scenarios: one TOML file gives both services' settings for a run.

Sections ``[scenario]`` (omega0, duration_s, disturbance, seed, well), ``[mwd]``
(with its ``profile``), ``[faults]``, ``[actuator]``, ``[top_drive]``, ``[surface]`` and
``[gateway]`` go to the plant; ``[law]`` (with ``sensing``), ``[safety]``, ``[clock]``,
``[status]`` and ``[alarms]`` to the controller, and ``[[operator]]`` tables (the driller's
actions) to its ``operator.script``;
``[loop]`` holds ``rate_hz`` (both sides' control period) and ``mode``.
Ports, paths and the transport are the harness's to fill in.  Built-in scenarios live in
``hil/scenarios/builtin/`` and are named by file stem; the first line of each, a comment,
says what it shows (``stickslip hil scenarios`` lists them).  A relative ``well`` (in
``[scenario]`` or ``[law]``) is read beside the scenario's file.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controller.config import ControllerConfig
from hil.scenarios.library import builtin_folder, builtin_scenarios
from plant_emulator.config import PlantConfig
from rigkit.settings import SettingsError, from_mapping

PLANT_SECTIONS = ("scenario", "mwd", "faults", "actuator", "top_drive", "surface", "gateway")
CONTROLLER_SECTIONS = ("law", "safety", "clock", "status", "alarms")


@dataclass(frozen=True)
class Scenario:
    name: str
    plant: dict[str, dict[str, Any]] = field(default_factory=dict)
    controller: dict[str, dict[str, Any]] = field(default_factory=dict)
    rate_hz: float = 100.0
    mode: str = "lockstep"

    def plant_config(self, overrides: dict[str, dict[str, Any]]) -> PlantConfig:
        data = merge_sections(self.plant, overrides)
        data.setdefault("loop", {}).update(mode=self.mode, control_rate_hz=self.rate_hz)
        return from_mapping(PlantConfig, data)

    @property
    def well(self) -> str:
        """The scenario's well file ("" for the paper's): the plant's string and the law's tau."""
        return str(self.plant.get("scenario", {}).get("well", ""))

    def controller_config(self, overrides: dict[str, dict[str, Any]]) -> ControllerConfig:
        data = merge_sections(self.controller, overrides)
        data.setdefault("law", {}).setdefault("well", self.well)
        data.setdefault("loop", {}).update(mode=self.mode, rate_hz=self.rate_hz)
        return from_mapping(ControllerConfig, data)


def merge_sections(
    base: dict[str, dict[str, Any]], extra: dict[str, dict[str, Any]]
) -> dict[str, Any]:
    out: dict[str, Any] = {k: dict(v) for k, v in base.items()}
    for section, values in extra.items():
        out.setdefault(section, {}).update(values)
    return out


def _resolve_wells(data: dict[str, Any], folder: Path) -> None:
    for section in ("scenario", "law"):
        body = data.get(section)
        if isinstance(body, dict) and isinstance(body.get("well"), str) and body["well"]:
            well = Path(body["well"])
            if not well.is_absolute():
                body["well"] = str(folder / well)


def scenario_from_mapping(data: dict[str, Any], name: str, folder: Path | None = None) -> Scenario:
    """A scenario from its TOML tables; ``folder`` is where relative well files are."""
    if folder is not None:
        _resolve_wells(data, folder)
    plant: dict[str, dict[str, Any]] = {}
    controller: dict[str, dict[str, Any]] = {}
    loop = data.get("loop", {})
    for section, body in data.items():
        if section == "loop":
            continue
        if section == "operator":  # [[operator]]: the driller's script, for the controller
            if not isinstance(body, list):
                raise SettingsError(f"{name}: operator actions are [[operator]] tables")
            controller["operator"] = {"script": body}
            continue
        if not isinstance(body, dict):
            raise SettingsError(f"{name}: [{section}] must be a table")
        if section in PLANT_SECTIONS:
            plant[section] = body
        elif section in CONTROLLER_SECTIONS:
            controller[section] = body
        else:
            raise SettingsError(f"{name}: unknown section [{section}]")
    unknown = set(loop) - {"rate_hz", "mode"}
    if unknown:
        raise SettingsError(f"{name}: unknown setting loop.{sorted(unknown)[0]}")
    scenario = Scenario(
        name,
        plant,
        controller,
        float(loop.get("rate_hz", 100.0)),
        str(loop.get("mode", "lockstep")),
    )
    scenario.plant_config({})  # validate both halves now, with clear errors
    scenario.controller_config({})
    return scenario


def load_scenario(name_or_path: str) -> Scenario:
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        try:
            text = path.read_text()
        except OSError as exc:
            raise SettingsError(f"{path}: cannot read: {exc.strerror}") from None
        name, folder = path.stem, path.parent
    else:
        resource = builtin_folder() / f"{name_or_path}.toml"
        if not resource.is_file():
            raise SettingsError(
                f"unknown scenario {name_or_path!r}; built in: {', '.join(builtin_scenarios())}"
            )
        text, name, folder = resource.read_text(), name_or_path, resource.parent
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{name}: not valid TOML: {exc}") from None
    return scenario_from_mapping(data, name, folder)
