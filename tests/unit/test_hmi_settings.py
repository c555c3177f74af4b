"""[hmi] and the users file: loopback unless told, never the wildcard, Sign & Encrypt off
loopback, HTTPS for a tablet; passwords only as salted hashes, checked in constant time."""

from __future__ import annotations

import subprocess
import sys

import pytest

from controller.hmi.settings import HmiSettings
from controller.hmi.users import Users, hash_password, verify_password
from rigkit.settings import SettingsError


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"opcua_endpoint": "opc.tcp://0.0.0.0:4840/"}, "wildcard"),
        ({"web_host": "0.0.0.0"}, "wildcard"),
        ({"web_host": "::", "allow_remote": True}, "wildcard"),
        ({"web_host": "::0", "allow_remote": True}, "wildcard"),
        ({"opcua_endpoint": "opc.tcp://[0:0::0]:4840/", "allow_remote": True}, "wildcard"),
        ({"opcua_endpoint": "opc.tcp://10.0.0.5:4840/"}, "not loopback"),
        ({"web_host": "192.168.1.20"}, "not loopback"),
        ({"opcua_endpoint": "opc.tcp://10.0.0.5:4840/", "allow_remote": True}, "sign_encrypt"),
        ({"opcua_security": "sign_encrypt"}, "opcua_certificate"),
        ({"opcua_security": "sign"}, "one of"),
        ({"web_host": "10.0.0.5", "allow_remote": True}, "HTTPS"),
        ({"opcua_endpoint": "http://127.0.0.1:4840/"}, "opc.tcp://"),
        ({"opcua_endpoint": "opc.tcp://127.0.0.1/"}, "give a port"),
        ({"opcua_endpoint": "opc.tcp://127.0.0.1:99999/"}, "opcua_endpoint"),
        ({"web_port": 0}, "web_port"),
        ({"units": "rps"}, "hmi.units"),
    ],
)
def test_bad_hmi_settings_are_refused_with_the_key(settings, message):
    with pytest.raises(SettingsError, match=message):
        HmiSettings(**settings)


@pytest.mark.process
def test_a_rig_endpoint_with_sign_and_encrypt_is_accepted():
    rig = HmiSettings(
        opcua_endpoint="opc.tcp://10.77.0.2:4840/stickslip/",
        allow_remote=True,
        opcua_security="sign_encrypt",
        opcua_certificate="/etc/c.pem",
        opcua_private_key="/etc/c.key",
    )
    assert rig.unit_factor == 1.0
    assert HmiSettings(units="rpm").unit_factor == pytest.approx(9.549296585513721)  # 60 / 2 pi


def test_passwords_are_salted_hashes():
    first, second = hash_password("drill-on", 1000), hash_password("drill-on", 1000)
    assert first != second  # salted
    assert "drill-on" not in first
    assert verify_password("drill-on", first) and not verify_password("drill-off", first)
    assert not verify_password("drill-on", "md5$1$00$00")
    assert not verify_password("drill-on", "pbkdf2_sha256$x$zz$00")


def test_the_users_file_admits_its_users_with_their_roles(tmp_path):
    path = tmp_path / "users.toml"
    path.write_text(
        f'[[user]]\nname = "driller"\nrole = "operator"\npassword = "{hash_password("a", 1000)}"\n'
        f'[[user]]\nname = "tv"\nrole = "viewer"\npassword = "{hash_password("b", 1000)}"\n'
    )
    users = Users.load(str(path))
    driller, viewer = users.authenticate("driller", "a"), users.authenticate("tv", "b")
    assert driller is not None and driller.may_write
    assert viewer is not None and not viewer.may_write
    assert users.authenticate("driller", "b") is None
    assert users.authenticate("nobody", "a") is None
    assert users.authenticate(None, None) is None
    assert Users.load("").authenticate("driller", "a") is None  # no file: nobody writes


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[[user]]\nname = "d"\nrole = "admin"\npassword = "pbkdf2_sha256$1$00$00"\n', "role"),
        ('[[user]]\nname = "d"\nrole = "operator"\npassword = "secret"\n', "hash"),
        ('[[user]]\nrole = "operator"\npassword = "pbkdf2_sha256$1$00$00"\n', "a name"),
        (
            '[[user]]\nname = "d"\nrole = "viewer"\npassword = "pbkdf2_sha256$1$00$00"\n' * 2,
            "twice",
        ),
        ("[[user]\n", "users_file"),
    ],
)
def test_a_bad_users_file_is_a_config_error(tmp_path, text, message):
    path = tmp_path / "users.toml"
    path.write_text(text)
    with pytest.raises(SettingsError, match=message):
        Users.load(str(path))
    with pytest.raises(SettingsError, match="users_file"):
        Users.load(str(tmp_path / "missing.toml"))


@pytest.mark.process
def test_the_users_command_prints_an_entry_that_loads(tmp_path):
    made = subprocess.run(
        [sys.executable, "-m", "controller.hmi.users", "driller"],
        input="drill-on\n",
        capture_output=True,
        text=True,
        check=True,
    )
    path = tmp_path / "users.toml"
    path.write_text(made.stdout)
    assert "drill-on" not in made.stdout
    assert Users.load(str(path)).authenticate("driller", "drill-on") is not None
    empty = subprocess.run(
        [sys.executable, "-m", "controller.hmi.users", "x"], input=b"\n", capture_output=True
    )
    assert empty.returncode == 2
