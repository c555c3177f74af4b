"""deploy/: the systemd units pass ``systemd-analyze verify`` strictly; the example configs load."""

from __future__ import annotations

import configparser
import shutil
import subprocess
from pathlib import Path

import pytest

from controller.config import ControllerConfig
from controller.settings import load_settings
from hil.harness.session import dump_toml
from plant_emulator.config import PlantConfig

ROOT = Path(__file__).resolve().parents[2]
UNITS = sorted((ROOT / "deploy" / "systemd").glob("stickslip*"))
SERVICES = [u for u in UNITS if u.suffix == ".service"]


def _render(tmp_path: Path, units=UNITS) -> list[Path]:
    out = []
    for unit in units:
        target = tmp_path / unit.name
        target.write_text(unit.read_text().replace("@PREFIX@", str(ROOT)))
        out.append(target)
    return out


def _verify(paths: list[Path]) -> subprocess.CompletedProcess[str]:
    tool = shutil.which("systemd-analyze")
    assert tool, "systemd-analyze is needed (.ci/run installs systemd)"
    return subprocess.run(
        [tool, "verify", "--recursive-errors=no", *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_every_unit_verifies_without_a_warning(tmp_path):
    assert {u.name for u in UNITS} >= {
        "stickslip-controller.service",
        "stickslip-plant.service",
        "stickslip-can-bridge.service",
        "stickslip.target",
    }
    result = _verify(_render(tmp_path))
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def test_the_check_catches_a_bad_key(tmp_path):
    (bad,) = _render(tmp_path, [ROOT / "deploy" / "systemd" / "stickslip-controller.service"])
    bad.write_text(bad.read_text().replace("WatchdogSec=", "WatchdogSecs="))
    assert _verify([bad]).stderr != ""


@pytest.mark.parametrize("unit", SERVICES, ids=lambda p: p.name)
def test_services_are_hardened_and_supervised(unit):
    parser = configparser.ConfigParser(strict=False, interpolation=None)
    parser.optionxform = str  # type: ignore[assignment,method-assign]
    parser.read_string(unit.read_text())
    service = parser["Service"]
    for key, value in {
        "NoNewPrivileges": "yes",
        "ProtectSystem": "strict",
        "PrivateTmp": "yes",
        "Restart": "on-failure",
        "User": "stickslip",
    }.items():
        assert service.get(key) == value, key
    if "bridge" not in unit.name:
        assert service.get("Type") == "notify"
        assert service.get("WatchdogSec")
        assert service.get("StateDirectory") == "stickslip"
        assert "/etc/stickslip/" in service["ExecStart"]
    assert "127.0.0.1" in service["ExecStart"] or "bridge" not in unit.name


def test_example_configs_load_and_stay_on_loopback():
    controller = load_settings(ControllerConfig, ROOT / "deploy" / "config" / "controller.toml")
    plant = load_settings(PlantConfig, ROOT / "deploy" / "config" / "plant.toml")
    endpoints = [
        *controller.zenoh.connect,
        *controller.zenoh.listen,
        *plant.zenoh.listen,
        *plant.zenoh.connect,
    ]
    assert endpoints and all("127.0.0.1" in e for e in endpoints)
    assert controller.trace.rrd_path.startswith("/var/lib/stickslip/")
    assert "127.0.0.1" in controller.can.channel


def test_dump_toml_round_trips():
    import tomllib

    data = {"a": {"x": 1.5, "y": [1, 2], "s": 'q"uote', "b": True}}
    assert tomllib.loads(dump_toml(data)) == data


def test_rig_example_config_parses_and_needs_allow_remote():
    from controller.transport.channel import TransportConfigError, require_loopback_endpoint

    rig = load_settings(
        ControllerConfig,
        ROOT / "deploy" / "config" / "controller-rig.toml",
        [f"law.well={ROOT / 'controller' / 'default_well.toml'}"],  # install.sh puts it there
    )
    assert rig.law.tau == pytest.approx(0.3718598929810013, rel=1e-12)
    assert rig.zenoh.allow_remote is True
    assert rig.can.interface == "socketcan"
    with pytest.raises(TransportConfigError):
        require_loopback_endpoint(rig.zenoh.connect[0])


def test_install_script_is_valid_bash():
    result = subprocess.run(
        ["bash", "-n", str(ROOT / "deploy" / "install.sh")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
