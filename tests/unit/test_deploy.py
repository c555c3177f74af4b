"""deploy/: the systemd units pass ``systemd-analyze verify`` strictly; the example configs load."""

from __future__ import annotations

import configparser
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from controller.config import ControllerConfig
from hil.harness.session import dump_toml
from plant_emulator.config import PlantConfig
from rigkit.router.service import RouterConfig
from rigkit.settings import SettingsError, load_settings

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


@pytest.mark.process
def test_every_unit_verifies_without_a_warning(tmp_path):
    assert {u.name for u in UNITS} >= {
        "stickslip-controller.service",
        "stickslip-plant.service",
        "stickslip-can-bridge.service",
        "stickslip-router.service",
        "stickslip.target",
    }
    result = _verify(_render(tmp_path))
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


@pytest.mark.process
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
        compiles = unit.name in ("stickslip-controller.service", "stickslip-plant.service")
        assert (service.get("CacheDirectory") == "stickslip") == compiles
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
    assert "127.0.0.1" in controller.link_settings("can").channel
    hmi = controller.hmi
    assert hmi.opcua and hmi.web and hmi.opcua_endpoint.startswith("opc.tcp://127.0.0.1:")
    assert hmi.web_host == "127.0.0.1" and not hmi.allow_remote and hmi.users_file == ""


def test_deploy_configs_write_to_the_state_directory_or_the_working_one(monkeypatch, tmp_path):
    # systemd's StateDirectory=stickslip gives $STATE_DIRECTORY=/var/lib/stickslip; from a
    # checkout the same configs write beside the caller
    for name in ("controller.toml", "plant.toml"):  # the rig ones also need /etc/stickslip
        cls = ControllerConfig if name.startswith("controller") else PlantConfig
        monkeypatch.setenv("STATE_DIRECTORY", str(tmp_path))
        config = load_settings(cls, ROOT / "deploy" / "config" / name)
        assert config.trace.rrd_path.startswith(str(tmp_path) + "/")
        assert config.trace.stats_path.startswith(str(tmp_path) + "/")
        monkeypatch.delenv("STATE_DIRECTORY")
        config = load_settings(cls, ROOT / "deploy" / "config" / name)
        assert not Path(config.trace.rrd_path).is_absolute()
    for unit in ("stickslip-controller.service", "stickslip-plant.service"):
        assert "StateDirectory=stickslip" in (ROOT / "deploy" / "systemd" / unit).read_text()


def test_dump_toml_round_trips():
    import tomllib

    data = {"a": {"x": 1.5, "y": [1, 2], "s": 'q"uote', "b": True}}
    assert tomllib.loads(dump_toml(data)) == data


@pytest.fixture(scope="module")
def bench_pki(tmp_path_factory):
    pki = tmp_path_factory.mktemp("pki")
    subprocess.run(["bash", str(ROOT / "deploy" / "bench-ca.sh"), str(pki)], check=True)
    return pki


def _rig(cls, name, pki, identity, *extra):
    tls = [
        f"zenoh.tls.root_ca={pki / 'ca.pem'}",
        f"zenoh.tls.certificate={pki / identity}.pem",
        f"zenoh.tls.private_key={pki / identity}.key",
    ]
    return load_settings(cls, ROOT / "deploy" / "config" / name, [*tls, *extra])


@pytest.mark.process
def test_rig_configs_are_mutual_tls_behind_the_router(bench_pki):
    well = f"law.well={ROOT / 'rigkit' / 'default_well.toml'}"  # install.sh puts it there
    rig = _rig(ControllerConfig, "controller-rig.toml", bench_pki, "controller", well)
    assert rig.law.tau == pytest.approx(0.3718598929810013, rel=1e-12)
    assert rig.zenoh.mode == "client" and rig.zenoh.tls.enabled
    assert rig.zenoh.connect == ["tls/10.77.0.1:7447"]
    assert rig.link_settings("can").interface == "socketcan"
    plant = _rig(PlantConfig, "plant-rig.toml", bench_pki, "plant")
    assert plant.zenoh.connect == rig.zenoh.connect and plant.gateway.allowed_writers == [1]
    assert rig.command.writer_id == 1
    # the controller signs with the key the gateway checks its commands against
    assert plant.gateway.key_files() == {1: rig.command.key_file}
    hmi = rig.hmi
    assert hmi.opcua_security == "sign_encrypt" and hmi.allow_remote and not hmi.web
    assert hmi.opcua_trusted_clients and hmi.users_file
    router = _rig(RouterConfig, "router-rig.toml", bench_pki, "router")
    assert router.zenoh.listen == rig.zenoh.connect and router.access.enabled
    assert router.access.controllers == ["controller"]
    # the same config over plain TCP, or without certificates, is refused
    with pytest.raises(SettingsError, match="beyond loopback only tls"):
        _rig(
            ControllerConfig,
            "controller-rig.toml",
            bench_pki,
            "controller",
            well,
            'zenoh.connect=["tcp/10.77.0.1:7447"]',
        )
    with pytest.raises(SettingsError, match=r"needs \[zenoh\.tls\]"):
        load_settings(
            ControllerConfig,
            ROOT / "deploy" / "config" / "controller-rig.toml",
            [well, "zenoh.tls.root_ca=", "zenoh.tls.certificate=", "zenoh.tls.private_key="],
        )


@pytest.mark.process
@pytest.mark.parametrize("unit", SERVICES, ids=lambda p: p.name)
def test_units_expose_at_most_2_5(tmp_path, unit):
    (rendered,) = _render(tmp_path, [unit])
    tool = shutil.which("systemd-analyze")
    assert tool
    result = subprocess.run(
        [tool, "security", "--offline=true", str(rendered)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    match = re.search(r"Overall exposure level for \S+: ([0-9.]+)", result.stdout)
    assert match, result.stdout + result.stderr
    assert float(match.group(1)) <= 2.5
    assert "IPAddressDeny=any" in unit.read_text()


@pytest.mark.process
def test_install_script_is_valid_bash():
    result = subprocess.run(
        ["bash", "-n", str(ROOT / "deploy" / "install.sh")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
