"""Every key of every service config, given hostile values of every type, in process:
each is refused with one line naming the key and exit status 2, or taken for a clean
start; nothing is ever written.  (The entry points themselves are checked once per
service, as processes, in ``tests/security/test_bad_config.py``.)

The services' own ``main`` runs here up to the point where the service would start: its
``run`` is replaced by one that opens what the real one opens first (the output files'
folders, the well), then returns.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import typing
from pathlib import Path
from typing import Any

import pytest

from controller.config import ControllerConfig
from plant_emulator.config import PlantConfig
from rigkit.command_auth import gateway_keys, key_from_setting
from rigkit.process.entry import CONFIG_ERRORS, service_main
from rigkit.router.service import RouterConfig
from rigkit.settings import spec_of
from rigkit.settings.describe import walk
from rigkit.telemetry import require_writable
from rigkit.well import WellError, load_well

HOSTILE = (
    "text",
    [1],
    {"a": 1},
    True,
    -1,
    0,
    1e300,
    -1e300,
    math.nan,
    math.inf,
    2**70,
)
CONFIGS = {"controller": ControllerConfig, "plant": PlantConfig, "router": RouterConfig}


@pytest.fixture(autouse=True)
def _bench_key_of_its_own(tmp_path, monkeypatch):
    """A config that names no command key uses the bench's, made here on first use."""
    monkeypatch.delenv("STATE_DIRECTORY", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))


def _keys(config: type) -> list[str]:
    out = []
    for section, cls in walk(config):
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if spec_of(f) is not None and not dataclasses.is_dataclass(hints[f.name]):
                out.append(f"{section}.{f.name}")
    return out


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


def _config_file(folder: Path, key: str, value: Any, traced: bool) -> Path:
    *tables, name = key.split(".")
    lines = [f"[{'.'.join(tables)}]", f"{name} = {_toml_value(value)}"]
    if traced and tables != ["trace"]:  # somewhere to write, should the config be taken
        lines += ["[trace]", f'rrd_path = "{folder}/x.rrd"']
    path = folder.parent / f"{folder.name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _first_steps(config: Any, stop: threading.Event) -> None:
    """What a service checks first on starting, without starting it."""
    trace = getattr(config, "trace", None)
    for key, path in trace.output_paths().items() if trace is not None else ():
        require_writable(key, path)
    if isinstance(config, PlantConfig):
        if config.scenario.well:
            load_well(config.scenario.well)
        gateway_keys(config.gateway.key_files())
    if isinstance(config, ControllerConfig):
        key_from_setting(config.command.key_file, "command.key_file")
        config.law.build(config.safety)


def _main(prog: str, config: type, path: Path) -> int:
    errors = (*CONFIG_ERRORS, WellError)
    return service_main(prog, None, config, _first_steps, ["--config", str(path)], errors)


CASES = [
    (service, key, value)
    for service, config in CONFIGS.items()
    for key in _keys(config)
    for value in HOSTILE
]


def test_the_walk_covers_every_table():
    keys = {key for service, config in CONFIGS.items() for key in _keys(config)}
    for key in ("law.product.bandwidth", "can.reconnect_interval_s", "access.controllers"):
        assert key in keys
    assert len(CASES) > 2000


@pytest.mark.parametrize(
    ("service", "key", "value"), CASES, ids=[f"{s}-{k}-{v!r}" for s, k, v in CASES]
)
def test_a_hostile_value_is_one_line_and_exit_2_or_a_clean_start(
    tmp_path, capsys, service, key, value
):
    folder = tmp_path / "out"
    folder.mkdir()
    path = _config_file(folder, key, value, service != "router")
    code = _main(f"stickslip-{service}", CONFIGS[service], path)
    err = capsys.readouterr().err.strip()
    assert list(folder.iterdir()) == [], "nothing may be written"
    if code == 0:
        assert err == ""
        return
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert key.split(".")[-1] in err or key.rsplit(".", 1)[0] in err, err


REFUSED = [  # configs a service once took and then crashed on, with what the refusal names
    ("controller", ["loop.duration_s=1e300"], "loop.duration_s"),
    ("controller", ["law.tau=1e300"], "law.tau"),
    ("controller", ["law.actuation_lead_s=1e300"], "law.actuation_lead_s"),
    ("controller", ["safety.max_extrapolation_s=1e300"], "safety.max_extrapolation_s"),
    ("controller", ["trace.flush_rows=100000000"], "trace.flush_rows"),
    ("controller", ["safety.min_speed=-1.0"], "safety.min_speed"),
    ("controller", ["safety.max_speed=1e6"], "safety.max_speed"),
    ("controller", ["trace.stats_path=/nonexistent/stats.json"], "trace.stats_path"),
    ("controller", ['can.interface="abc"'], "can.interface"),
    ("controller", ["loop.rate_hz=0"], "loop.rate_hz"),
    ("controller", ['zenoh.connect=["tcp/0.0.0.0:7447"]'], "no wildcard address"),
    ("controller", ['zenoh.connect=["tcp/10.0.0.1:7447"]'], "only loopback"),
    ("controller", ["trace.rotate_minutes=0.5"], "trace.rotate_minutes"),
    ("controller", ["trace.rrd_path=/nonexistent/c.rrd"], "trace.rrd_path"),
    ("controller", ["law.product.bandwidth=5.0"], "law.product.bandwidth"),
    ("controller", ["law.bandwidth=0.5"], "[law.product] bandwidth"),
    ("plant", ["mwd.sample_rate_hz=1e-300"], "mwd.sample_rate_hz"),
    ("plant", ["scenario.seed=-1"], "scenario.seed"),
    ("plant", ["trace.trace_path=/nonexistent/plant_trace.npz"], "trace.trace_path"),
    ("plant", ["mwd.dropout=2"], "mwd.dropout"),
    ("plant", ["scenario.well=/nonexistent.toml"], "cannot read"),
    ("plant", ["trace.keep_files=4"], "must contain {start}"),
    ("plant", ["mwd.profile=[1]"], "mwd.profile"),
    ("plant", ['gateway.writer_keys={1 = "/nonexistent.key"}'], "gateway.writer_keys.1"),
    ("controller", ["command.key_file=/nonexistent.key"], "command.key_file"),
    ("router", ["access.enabled=true"], "access.enabled"),
]


@pytest.mark.parametrize(("service", "overrides", "named"), REFUSED)
def test_each_config_once_taken_and_crashed_on_is_refused_naming_it(
    tmp_path, capsys, service, overrides, named
):
    sets = [arg for o in overrides for arg in ("--set", o)]
    if service != "router" and not overrides[0].startswith("trace.rrd_path"):
        sets += ["--set", f"trace.rrd_path={tmp_path}/x.rrd"]
    code = service_main(
        f"stickslip-{service}",
        None,
        CONFIGS[service],
        _first_steps,
        sets,
        (*CONFIG_ERRORS, WellError),
    )
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and named in err, err


def test_a_well_too_long_for_the_plant_names_its_field(tmp_path, capsys):
    text = (Path(__file__).resolve().parents[2] / "rigkit" / "default_well.toml").read_text()
    far = tmp_path / "far.toml"
    far.write_text(text.replace("length_m = 1172.0", "length_m = 1e7"))
    code = service_main(
        "stickslip-plant",
        None,
        PlantConfig,
        _first_steps,
        ["--set", f"scenario.well={far}", "--set", f"trace.rrd_path={tmp_path}/x.rrd"],
        (*CONFIG_ERRORS, WellError),
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "string.length_m" in err and len(err.splitlines()) == 1, err
