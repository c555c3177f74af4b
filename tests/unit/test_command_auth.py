"""Command-signing keys: the files a writer and the gateway read, and the bench's shared
key, against the rules of ``rigkit.command_auth``."""

from __future__ import annotations

import dataclasses
import os
import re
import stat

import pytest

from rigkit.command_auth import (
    TAG_BYTES,
    ActionGate,
    UnauthenticatedActionError,
    WriterKeys,
    authentic,
    bench_key_path,
    gateway_keys,
    hmi_keys,
    key_from_setting,
    read_key_file,
    signed,
    signed_action,
    write_key_file,
)
from rigkit.settings import SettingsError
from rigkit.wire import TopDriveCommand


def test_a_new_key_is_the_owners_only_and_never_replaced(tmp_path):
    path = tmp_path / "keys" / "writer-1.key"
    write_key_file(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert re.fullmatch(r"[0-9a-f]{64}\n", path.read_text())
    key = read_key_file(path, "command.key_file")
    with pytest.raises(FileExistsError):
        write_key_file(path)
    assert read_key_file(path, "command.key_file") == key
    assert [p.name for p in path.parent.iterdir()] == ["writer-1.key"]  # no temporary left


@pytest.mark.parametrize(
    ("content", "mode", "message"),
    [
        ("ab" * 32, 0o644, r"readable by others \(mode 0644\); chmod 600 it"),
        ("ab" * 32, 0o640, r"readable by others \(mode 0640\)"),
        ("ab" * 31, 0o600, r"must hold 64 hex digits"),
        ("zz" * 32, 0o600, r"must hold 64 hex digits"),
        ("ab" * 33, 0o600, r"must hold 64 hex digits"),
        ("a b" * 21 + "c", 0o600, r"must hold 64 hex digits"),
    ],
)
def test_a_key_file_shared_or_malformed_is_refused_naming_the_setting(
    tmp_path, content, mode, message
):
    path = tmp_path / "k"
    path.write_text(content)
    os.chmod(path, mode)
    with pytest.raises(SettingsError, match=r"^gateway\.writer_keys\.1: key file .*" + message):
        read_key_file(path, "gateway.writer_keys.1")
    os.chmod(path, 0o400)  # read-only for its owner is fine when the digits are right
    if content == "ab" * 32:
        assert read_key_file(path, "x") == bytes.fromhex("ab" * 32)


def test_a_missing_key_file_or_a_folder_is_refused(tmp_path):
    with pytest.raises(SettingsError, match=r"^command\.key_file: cannot read key file"):
        read_key_file(tmp_path / "absent", "command.key_file")
    with pytest.raises(SettingsError, match=r"^command\.key_file: cannot read key file"):
        read_key_file(tmp_path, "command.key_file")


def test_the_bench_key_is_made_once_where_the_service_keeps_its_state(tmp_path, monkeypatch):
    monkeypatch.delenv("STATE_DIRECTORY", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    assert bench_key_path() == tmp_path / "config" / "stickslip" / "bench.key"
    first = key_from_setting("", "command.key_file")
    assert key_from_setting("", "gateway.writer_keys") == first  # the other service's read
    assert gateway_keys({}).key_for(12345) == first
    monkeypatch.setenv("STATE_DIRECTORY", f"{tmp_path / 'state'}:{tmp_path / 'other'}")
    assert bench_key_path() == tmp_path / "state" / "bench.key"
    assert key_from_setting("", "command.key_file") != first


def test_the_gateways_keys_are_per_writer_when_named(tmp_path):
    one, two = tmp_path / "1.key", tmp_path / "2.key"
    write_key_file(one)
    write_key_file(two)
    keys = gateway_keys({1: str(one), 2: str(two)})
    assert keys.key_for(1) == read_key_file(one, "")
    assert keys.key_for(2) != keys.key_for(1) and keys.key_for(3) is None
    with pytest.raises(SettingsError, match=r"^gateway\.writer_keys\.3: cannot read"):
        gateway_keys({1: str(one), 3: str(tmp_path / "3.key")})


def test_a_tag_covers_every_field():
    key = bytes(32)
    cmd = signed(TopDriveCommand(1, 2, 3.0, 0, 4, 5, 6), key)
    assert len(cmd.tag) == TAG_BYTES and authentic(cmd, key)
    for change in (
        {"t_ns": 2},
        {"seq": 3},
        {"omega": 3.5},
        {"source": 1},
        {"writer": 5},
        {"epoch": 6},
        {"probes": 7},
    ):
        assert not authentic(dataclasses.replace(cmd, **change), key), change
    assert not authentic(cmd, bytes([1]) + bytes(31))
    assert WriterKeys({1: key}).key_for(1) == key


# --- signed operator actions ------------------------------------------------------------------

HMI_KEY = bytes(range(1, 33))
NOW = 1_800_000_000 * 10**9  # the controller's wall clock, ns


def _gate():
    return ActionGate(WriterKeys({"rig-hmi": HMI_KEY}))


def _envelope(**kw):
    import json

    fields = {"action": {"setpoint": 6.0}, "hmi": "rig-hmi", "user": "driller", "key": HMI_KEY}
    fields.update(kw)
    payload = signed_action(
        fields["action"], fields["hmi"], fields["user"], fields["key"], fields.get("t_ns", NOW)
    )
    return json.loads(payload)


def test_a_signed_action_opens_with_its_hmi_and_user_once():
    gate = _gate()
    assert gate.open(_envelope(), NOW) == ({"setpoint": 6.0}, "rig-hmi", "driller")
    with pytest.raises(UnauthenticatedActionError, match="a replay"):
        gate.open(_envelope(), NOW)  # the same again
    assert gate.open(_envelope(t_ns=NOW + 1), NOW)[0] == {"setpoint": 6.0}


@pytest.mark.parametrize(
    ("envelope", "why"),
    [
        ({"setpoint": 6.0}, r"not a signed action"),
        ({"body": 5, "mac": "00"}, r"body and mac must be strings"),
        ({"body": "{", "mac": "00"}, r"its body is not JSON"),
        ({"body": '{"action": {}}', "mac": "00"}, r"needs action, hmi, user and t_ns"),
    ],
)
def test_what_is_not_a_signed_action_is_refused_saying_why(envelope, why):
    with pytest.raises(UnauthenticatedActionError, match=why):
        _gate().open(envelope, NOW)


def test_a_forged_altered_stale_or_unknown_action_is_refused():
    gate = _gate()
    with pytest.raises(UnauthenticatedActionError, match="a bad signature for HMI 'rig-hmi'"):
        gate.open(_envelope(key=bytes(32)), NOW)
    altered = _envelope()
    altered["body"] = altered["body"].replace("6.0", "60.0")
    with pytest.raises(UnauthenticatedActionError, match="a bad signature"):
        gate.open(altered, NOW)
    with pytest.raises(UnauthenticatedActionError, match=r"no key for HMI 'laptop'"):
        gate.open(_envelope(hmi="laptop"), NOW)
    with pytest.raises(UnauthenticatedActionError, match=r"its time is -61 s from ours"):
        gate.open(_envelope(t_ns=NOW - 61 * 10**9), NOW)
    assert gate.open(_envelope(t_ns=NOW - 60 * 10**9), NOW)[1] == "rig-hmi"  # at the edge
    with pytest.raises(UnauthenticatedActionError, match="t_ns an integer"):
        gate.open(_envelope(t_ns=True), NOW)


def test_the_shared_key_opens_any_hmis_action(tmp_path, monkeypatch):
    monkeypatch.delenv("STATE_DIRECTORY", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    keys = hmi_keys({})
    local = key_from_setting("", "command.key_file")  # one local secret on a bench
    assert keys.key_for("anything") == local
    named = tmp_path / "hmi.key"
    write_key_file(named)
    assert hmi_keys({"rig-hmi": str(named)}).key_for("anything") is None


def test_the_signing_example_of_docs_operator_md_runs_as_written(capsys):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "operator.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    exec(code, {})
    assert capsys.readouterr().out.strip() == "({'setpoint': 6.0}, 'rig-hmi', 'driller')"
