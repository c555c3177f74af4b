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
    WriterKeys,
    authentic,
    bench_key_path,
    gateway_keys,
    key_from_setting,
    read_key_file,
    signed,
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
    assert bench_key_path() == tmp_path / "config" / "stickslip" / "bench-writer.key"
    first = key_from_setting("", "command.key_file")
    assert key_from_setting("", "gateway.writer_keys") == first  # the other service's read
    assert gateway_keys({}).key_for(12345) == first
    monkeypatch.setenv("STATE_DIRECTORY", f"{tmp_path / 'state'}:{tmp_path / 'other'}")
    assert bench_key_path() == tmp_path / "state" / "bench-writer.key"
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
