"""A scenario: one typed description of a run, for ``simulate``, ``hil run``, ``compare``
and ``map`` alike.

A :class:`Scenario` holds the plant's configuration (:class:`PlantConfig`), the
controller's (:class:`ControllerConfig`), the well the plant plays and the well the law
is told (its estimate: ``[law] well``, never the plant's own unless the scenario says
so), and what the run must show (``[expect]``, :class:`Expectation`).  It is read from a
TOML file (:func:`load_scenario`), from tables (:func:`scenario_from_mapping`) or built for
a study (:func:`engagement`); every engine runs it: the compiled loop and the runtime in
virtual time (:mod:`hil.engines`), the services as processes (:mod:`hil.harness`).

TOML sections: ``[scenario]`` (omega0, duration_s, disturbance, seed, well), ``[mwd]``
(with its ``profile``), ``[faults]``, ``[actuator]``, ``[top_drive]``, ``[surface]``,
``[gateway]``, ``[drawworks]`` and ``[[formation]]`` go to the plant; ``[law]`` (with
``sensing``, ``well`` and the laws' ``[law.NAME]`` tables), ``[safety]``, ``[clock]``,
``[status]``, ``[alarms]`` and ``[wob]`` to the controller, and ``[[operator]]`` tables
(the driller's actions) to its ``operator.script``; ``[loop]`` holds ``rate_hz`` (both
sides' control period) and ``mode``; ``[expect]`` what the run must show.  Ports, paths
and the transport are the harness's to fill in.  A relative ``well`` is read beside the
scenario's file.  Without ``[law] well`` the law is told the plant's well (a rig knows
the string it drilled); ``well = ""`` in ``[law]`` tells it the paper's table.  ``[law]
mode = "none"`` is the open loop (the top drive holds ``omega0``; offline only).
Built-in scenarios live in ``hil/scenarios/builtin/`` and are named by file stem; the
first line of each, a comment, says what it shows (``stickslip hil scenarios`` lists
them).
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from controller.config import ControllerConfig
from controller.laws import KernelLaw
from controller.safety import SafetySettings
from hil.scenarios.expectation import Expectation
from hil.scenarios.library import builtin_folder, builtin_scenarios
from plant_emulator.config import PlantConfig
from plant_emulator.formation import check_schedule
from rigkit.settings import SettingsError, from_mapping, require
from rigkit.well import Well, WellError, default_well, load_well

PLANT_SECTIONS = (
    "scenario",
    "mwd",
    "faults",
    "actuator",
    "top_drive",
    "surface",
    "gateway",
    "drawworks",
    "formation",
)
CONTROLLER_SECTIONS = ("law", "safety", "clock", "status", "alarms", "operator", "wob")
LOOP_KEYS = ("rate_hz", "mode", "max_step_s")
OPEN_LOOP = "none"
DEFAULT_RATE_HZ = 100.0
DEFAULT_MODE = "lockstep"


@dataclass(frozen=True)
class Scenario:
    """One run, typed: see the module docstring.  ``tables`` are the TOML tables it was
    read from (relative wells resolved), from which a changed scenario is made again;
    ``plant_tables`` and ``controller_tables`` the services' tables it gives them."""

    name: str
    plant: PlantConfig
    controller: ControllerConfig
    well: Well
    law_well: Well
    expect: Expectation = field(default_factory=Expectation)
    open_loop: bool = False
    tables: Mapping[str, Any] = field(default_factory=dict, repr=False)
    plant_tables: Mapping[str, Any] = field(default_factory=dict, repr=False)
    controller_tables: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @property
    def mode(self) -> str:
        return self.controller.loop.mode

    @property
    def rate_hz(self) -> float:
        return self.controller.loop.rate_hz

    @property
    def transport(self) -> str:
        return self.plant.mwd.transport

    @property
    def omega0(self) -> float:
        return self.plant.scenario.omega0

    @property
    def duration_s(self) -> float:
        return self.plant.scenario.duration_s

    @property
    def setpoint(self) -> float:
        """The request at the start (the law's ``setpoint``)."""
        return self.controller.law.setpoint

    def law(self, safety: SafetySettings | None = None) -> KernelLaw:
        """The law as the controller builds it: on the well it is told."""
        return self.controller.law.build(safety or self.controller.safety, self.law_well)

    def with_tables(self, changes: Mapping[str, Any], name: str | None = None) -> Scenario:
        """The same scenario with some tables' keys changed (``{"law": {"setpoint": 5}}``),
        validated again; its in-memory wells are kept unless a change names a well file."""
        tables = merge_tables(self.tables, changes)
        names_plant_well = "well" in changes.get("scenario", {})
        names_law_well = "well" in changes.get("law", {})
        return scenario_from_mapping(
            tables,
            name or self.name,
            well=None if names_plant_well else self.well,
            law_well=None if names_law_well or names_plant_well else self.law_well,
        )

    def with_wells(self, well: Well | None = None, law_well: Well | None = None) -> Scenario:
        """The same scenario on other wells (the law's tau follows its own)."""
        return scenario_from_mapping(
            self.tables,
            self.name,
            well=well or self.well,
            law_well=law_well or self.law_well,
        )

    def described_wells(self) -> dict[str, dict[str, Any]]:
        """What the summary says of the wells: the plant's and the one the law was told."""
        law = self.controller.law
        plant_path = self.plant.scenario.well or (
            "the paper's table" if self.well == default_well() else "a well given in memory"
        )
        if law.well:
            law_path = law.well
        elif self.law_well == self.well:
            law_path = plant_path  # told the plant's own well: no estimate was given
        else:
            law_path = "an estimate given in memory"
        return {
            "well": {"path": plant_path, "tau": self.well.constants().tau},
            "law_well": {
                "path": law_path,
                "tau": law.tau,
                "impedance": law.observer_impedance(self.law_well),
            },
        }


def merge_tables(base: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` laid over it, table by table (lists replaced whole)."""
    out: dict[str, Any] = copy.deepcopy(dict(base))
    for key, value in changes.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = merge_tables(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


RELATIVE_FILES = (("scenario", "well"), ("law", "well"), ("drawworks", "wob_log"))


def _resolve_wells(data: dict[str, Any], folder: Path) -> None:
    """The files a scenario names (its wells, a drawworks' WOB log) read beside it."""
    for section, key in RELATIVE_FILES:
        body = data.get(section)
        if isinstance(body, dict) and isinstance(body.get(key), str) and body[key]:
            path = Path(body[key])
            if not path.is_absolute():  # absolute: the services run in another folder
                body[key] = str((folder / path).absolute())


def _split(data: Mapping[str, Any], name: str) -> tuple[dict[str, Any], dict[str, Any], Any, bool]:
    """The plant's tables, the controller's, the ``[expect]`` table and the open loop."""
    plant: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    loop = data.get("loop", {})
    if not isinstance(loop, dict):
        raise SettingsError(f"{name}: [loop] must be a table")
    unknown = set(loop) - set(LOOP_KEYS)
    if unknown:
        raise SettingsError(f"{name}: unknown setting loop.{sorted(unknown)[0]}")
    for section, body in data.items():
        if section in ("loop", "expect"):
            continue
        if section == "operator":  # [[operator]]: the driller's script, for the controller
            if not isinstance(body, list):
                raise SettingsError(f"{name}: operator actions are [[operator]] tables")
            controller["operator"] = {"script": body}
        elif section == "formation":  # [[formation]]: changes of the rock, for the plant
            if not isinstance(body, list):
                raise SettingsError(f"{name}: formation changes are [[formation]] tables")
            plant["formation"] = body
        elif not isinstance(body, dict):
            raise SettingsError(f"{name}: [{section}] must be a table")
        elif section in PLANT_SECTIONS:
            plant[section] = copy.deepcopy(body)
        elif section in CONTROLLER_SECTIONS:
            controller[section] = copy.deepcopy(body)
        else:
            raise SettingsError(f"{name}: unknown section [{section}]")
    law = controller.setdefault("law", {})
    open_loop = law.get("mode") == OPEN_LOOP
    if open_loop:
        law["mode"] = ControllerConfig().law.mode  # the controller's default, never run
    rate = loop.get("rate_hz", DEFAULT_RATE_HZ)
    mode = loop.get("mode", DEFAULT_MODE)
    plant["loop"] = {"mode": mode, "control_rate_hz": rate}
    if "max_step_s" in loop:
        plant["loop"]["max_step_s"] = loop["max_step_s"]
    controller["loop"] = {"mode": mode, "rate_hz": rate}
    transport = plant.get("mwd", {}).get("transport")
    if transport is not None:
        controller["mwd"] = {"transport": transport}
    return plant, controller, data.get("expect", {}), open_loop


def check_wob(controller: ControllerConfig, plant: PlantConfig, well: Well) -> None:
    """A ``[wob]`` mode needs a drawworks, and every WOB the driller or the controller
    may ask for must lie within the drawworks' range."""
    wob, drawworks = controller.wob, plant.drawworks
    require(
        wob.mode == "off" or drawworks.enabled,
        f"wob.mode: {wob.mode!r} needs a drawworks ([drawworks] enabled = true)",
    )
    if wob.mode == "off":
        return
    driller = wob.driller_wob_n if wob.driller_wob_n >= 0 else well.weight_on_bit_n
    asked = [("wob.driller_wob_n", driller)]
    asked += [("operator.wob_n", a.wob_n) for a in controller.operator.script if a.wob_n]
    lo, hi = drawworks.min_wob_n, drawworks.max_wob_n
    lowest = wob.min_fraction if wob.mode == "command" else 1.0
    for key, value in asked:
        span = f"{value:g} N" if lowest == 1.0 else f"{lowest * value:g} to {value:g} N"
        require(
            lo <= lowest * value and value <= hi,
            f"{key}: {span} (commanded) outside [drawworks.min_wob_n, drawworks.max_wob_n] "
            f"= [{lo:g}, {hi:g}] N",
        )


def scenario_from_mapping(
    data: Mapping[str, Any],
    name: str,
    folder: Path | None = None,
    well: Well | None = None,
    law_well: Well | None = None,
) -> Scenario:
    """A scenario from its TOML tables; ``folder`` is where relative well files are.
    ``well`` and ``law_well`` give wells in memory (a study's cells) instead of files."""
    tables = copy.deepcopy(dict(data))
    if folder is not None:
        _resolve_wells(tables, folder)
    plant_tables, ctl_tables, expect_table, open_loop = _split(tables, name)
    plant_file = plant_tables.get("scenario", {}).get("well", "")
    law_table = ctl_tables["law"]
    told_the_plant_s = "well" not in law_table
    if told_the_plant_s and isinstance(plant_file, str):
        law_table["well"] = plant_file  # the string the rig drilled, which it knows
    plant_well = well or _well_file(plant_file, "scenario.well")
    if law_well is None:
        law_well = plant_well if told_the_plant_s else _well_file(law_table["well"], "law.well")
    if not law_table.get("tau"):
        law_table["tau"] = law_well.constants().tau  # the law's delay: its own well's
    plant = from_mapping(PlantConfig, plant_tables)
    check_schedule(plant.formation, plant_well)
    plant.drawworks.check_well(plant_well)
    controller = from_mapping(ControllerConfig, ctl_tables)
    check_wob(controller, plant, plant_well)
    expect = from_mapping(Expectation, expect_table, "expect")
    scenario = Scenario(
        name,
        plant,
        controller,
        plant_well,
        law_well,
        expect,
        open_loop,
        tables,
        copy.deepcopy(plant_tables),
        copy.deepcopy(ctl_tables),
    )
    if not open_loop:
        scenario.law()  # a tuning the well cannot take is refused now, naming its bound
        check_estimate(controller.law.tau, plant_well)
    return scenario


ESTIMATE_FACTOR = 2.0


def check_estimate(law_tau: float, plant_well: Well) -> None:
    """The law's delay estimate within a factor 2 of the string it runs on: farther off no
    delay compensation holds (the compiled engine's history ends at one round trip), and
    the run would say nothing of the law."""
    plant_tau = plant_well.constants().tau
    ratio = law_tau / plant_tau
    require(
        1.0 / ESTIMATE_FACTOR < ratio < ESTIMATE_FACTOR,
        f"law.well: the law's delay estimate {law_tau:.4g} s is {ratio:.2f} times the "
        f"plant's {plant_tau:.4g} s; an estimate must lie within a factor "
        f"{ESTIMATE_FACTOR:g} of the string it runs on",
    )


def _well_file(path: Any, key: str) -> Well:
    if not isinstance(path, str):
        raise SettingsError(f"{key}: expected a path, got {path!r}")
    try:
        return load_well(path) if path else default_well()
    except WellError as exc:
        raise SettingsError(f"{key}: {exc}") from None


def read_scenario_file(path: Path) -> tuple[dict[str, Any], str, Path]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise SettingsError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        return tomllib.loads(text), path.stem, path.parent
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{path.stem}: not valid TOML: {exc}") from None


def load_scenario(name_or_path: str) -> Scenario:
    path = Path(name_or_path)
    if not (path.suffix == ".toml" or path.exists()):
        path = builtin_folder() / f"{name_or_path}.toml"
        if not path.is_file():
            raise SettingsError(
                f"unknown scenario {name_or_path!r}; built in: {', '.join(builtin_scenarios())}"
            )
    data, name, folder = read_scenario_file(path)
    return scenario_from_mapping(data, name, folder)


def engagement(
    omega0: float,
    law: str = OPEN_LOOP,
    *,
    setpoint: float | None = None,
    duration_s: float = 30.0,
    tuning: Mapping[str, Any] | None = None,
    well: Well | None = None,
    law_well: Well | None = None,
    rate_hz: float = 200.0,
    tables: Mapping[str, Any] | None = None,
    name: str = "engagement",
) -> Scenario:
    """A study's run: the bit engages with the top drive at ``omega0`` and ``law`` (or
    the open loop ``none``) is asked for ``setpoint`` (default ``omega0``, (26)'s Omega0),
    on ``well`` (default: the paper's table), the law told ``law_well`` (default: the
    plant's well), at ``rate_hz``; ``tables`` lays any other keys over it."""
    law_table: dict[str, Any] = {"mode": law, "setpoint": omega0 if setpoint is None else setpoint}
    if tuning:
        law_table[law] = dict(tuning)
    data: dict[str, Any] = {
        "scenario": {"omega0": omega0, "duration_s": duration_s},
        "law": law_table,
        "loop": {"rate_hz": rate_hz, "mode": DEFAULT_MODE},
    }
    data = merge_tables(data, tables or {})
    plant_well = well or default_well()
    return scenario_from_mapping(data, name, well=plant_well, law_well=law_well or plant_well)


def with_safety(scenario: Scenario, safety: SafetySettings) -> Scenario:
    """The scenario with the controller's ``[safety]`` replaced by ``safety`` (the ideal
    velocity source of the offline studies is a :meth:`SafetySettings.unchecked`)."""
    return replace(scenario, controller=replace(scenario.controller, safety=safety))


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file, from the declarations of its tables."""
    from controller.operator import OperatorAction
    from plant_emulator.formation import FormationChange
    from rigkit.settings.declare import type_hints
    from rigkit.settings.describe import SCHEMA_DIALECT, table_schema

    properties: dict[str, Any] = {}
    for config, names in ((PlantConfig, PLANT_SECTIONS), (ControllerConfig, CONTROLLER_SECTIONS)):
        hints = type_hints(config)
        for name in names:
            if name in hints and isinstance(hints[name], type):
                properties[name] = table_schema(hints[name])
    law = properties["law"]["properties"]["mode"]
    law["enum"] = [OPEN_LOOP, *law["enum"]]
    properties["operator"] = {"type": "array", "items": table_schema(OperatorAction)}
    properties["formation"] = {"type": "array", "items": table_schema(FormationChange)}
    properties["loop"] = {
        "type": "object",
        "properties": {
            "rate_hz": {"type": "number", "minimum": 1.0, "maximum": 5000.0},
            "mode": {"enum": ["lockstep", "realtime"]},
            "max_step_s": {"type": "number", "minimum": 1e-5, "maximum": 0.01},
        },
        "additionalProperties": False,
    }
    properties["expect"] = table_schema(Expectation)
    return {
        "$schema": SCHEMA_DIALECT,
        "title": "A scenario (stickslip)",
        "type": "object",
        "properties": properties,
        "additionalProperties": False,
    }
