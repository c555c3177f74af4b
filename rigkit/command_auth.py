"""Authenticated top-drive commands and operator actions: each signed with its sender's key.

A :class:`~rigkit.wire.TopDriveCommand` ends in a 16-byte tag, HMAC-SHA256 of every byte
before it (magic, version, time, sequence, speed, source, writer, epoch, probes) under the
writer's secret key, cut to 16 bytes; a :class:`~rigkit.wire.WobCommand` to the drawworks
is signed alike, with the same writer's key.  The top-drive gateway checks the tag against the key
it was given for that writer (``[gateway] writer_keys``), so a writer id, epoch or sequence
number copied off the wire is worth nothing without the key.

A key file holds 32 random bytes as 64 hex digits (a trailing newline allowed), readable
by its owner only (mode 0600 or 0400): ``stickslip writer-key FILE`` makes one.  A bench
where nothing names a key shares one local secret, made on first use by whichever service
starts first: ``bench.key`` in systemd's ``STATE_DIRECTORY`` (the units share
``/var/lib/stickslip``), else ``$XDG_CONFIG_HOME/stickslip`` or ``~/.config/stickslip``;
only the user the services run as can read it.

An operator action on Zenoh (``stickslip/operator/action``) is signed the same way by the
HMI that sends it (:func:`signed_action`, :class:`ActionGate`): the controller checks it
against ``[hmi] zenoh_keys`` (HMI name: key file; empty: the bench's shared key), so a
process that reaches the Zenoh port, on a bench too, cannot act without the key.
"""

from __future__ import annotations

import hmac
import json
import os
import secrets
import stat
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

from rigkit.settings import SettingsError
from rigkit.wire import TopDriveCommand, WobCommand

Signed = TypeVar("Signed", TopDriveCommand, WobCommand)

KEY_BYTES = 32
TAG_BYTES = 16
BENCH_KEY_NAME = "bench.key"


def tag_of(body: bytes, key: bytes) -> bytes:
    """The tag of a command's bytes before its tag."""
    return hmac.digest(key, body, "sha256")[:TAG_BYTES]


def signed(cmd: Signed, key: bytes) -> Signed:
    """``cmd`` with its tag under ``key``."""
    return replace(cmd, tag=tag_of(cmd.body(), key))


def signed_payload(cmd: TopDriveCommand | WobCommand, key: bytes) -> bytes:
    """``signed(cmd, key).encode()``, the body packed once."""
    body = cmd.body()
    return body + tag_of(body, key)


def authentic(cmd: TopDriveCommand | WobCommand, key: bytes, body: bytes | None = None) -> bool:
    """Whether ``cmd``'s tag is the one ``key`` gives its bytes (constant time): ``body``,
    the bytes it came in before its tag, when given (else packed again)."""
    return hmac.compare_digest(cmd.tag, tag_of(cmd.body() if body is None else body, key))


def bench_key_path() -> Path:
    """Where a bench's shared key lives (see the module's docstring)."""
    if os.environ.get("STATE_DIRECTORY"):
        return Path(os.environ["STATE_DIRECTORY"].split(":")[0]) / BENCH_KEY_NAME
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "stickslip" / BENCH_KEY_NAME


def write_key_file(path: Path) -> None:
    """A new key at ``path`` (mode 0600); refuses to replace one."""
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=".writer-key-")
    try:
        os.write(fd, (secrets.token_hex(KEY_BYTES) + "\n").encode())
        os.fsync(fd)
        os.close(fd)
        os.link(temporary, path)  # whole, and only if absent: two services may race here
    finally:
        os.unlink(temporary)


def read_key_file(path: Path, key_name: str) -> bytes:
    """The key in ``path``; a missing, unreadable, shared or malformed file raises
    :class:`SettingsError` naming ``key_name`` (the setting that names the file)."""
    try:
        info = path.stat()
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or "not ASCII hex"
        raise SettingsError(f"{key_name}: cannot read key file {path}: {reason}") from None
    if not stat.S_ISREG(info.st_mode):
        raise SettingsError(f"{key_name}: key file {path} is not a regular file")
    if info.st_mode & 0o077:
        raise SettingsError(
            f"{key_name}: key file {path} is readable by others "
            f"(mode {stat.S_IMODE(info.st_mode):04o}); chmod 600 it"
        )
    digits = text.strip()
    try:
        key = bytes.fromhex(digits)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES or len(digits) != 2 * KEY_BYTES:
        raise SettingsError(
            f"{key_name}: key file {path} must hold {2 * KEY_BYTES} hex digits "
            "(stickslip writer-key FILE makes one)"
        )
    return key


def key_from_setting(value: str, key_name: str) -> bytes:
    """The key a setting names: its file, or the bench's shared key (made if absent) when
    the setting is empty."""
    if value:
        return read_key_file(Path(value), key_name)
    path = bench_key_path()
    if not path.exists():
        try:
            write_key_file(path)
        except FileExistsError:
            pass  # another service made it first
        except OSError as exc:
            raise SettingsError(
                f"{key_name}: cannot make the bench key {path}: {exc.strerror}"
            ) from None
    return read_key_file(path, f"{key_name} (the bench key)")


@dataclass(frozen=True)
class WriterKeys:
    """The keys signed messages are checked against: one per sender (a writer id for the
    gateway, an HMI's name for the operator actions), or, on a bench that names none, the
    shared key for every sender."""

    by_sender: Mapping[int | str, bytes] = field(default_factory=dict)
    shared: bytes | None = None

    def key_for(self, sender: int | str) -> bytes | None:
        return self.by_sender.get(sender, self.shared if not self.by_sender else None)


def keys_from_files(files: Mapping[Any, str], key_name: str) -> WriterKeys:
    """The keys a setting names (sender: key file, each refused naming ``key_name.SENDER``);
    none named: the bench's shared key."""
    if not files:
        return WriterKeys(shared=key_from_setting("", key_name))
    return WriterKeys({s: read_key_file(Path(p), f"{key_name}.{s}") for s, p in files.items()})


def hmi_keys(hmi_files: Mapping[str, str]) -> WriterKeys:
    """The keys the operator actions on Zenoh are checked against: ``[hmi] zenoh_keys``."""
    return keys_from_files(hmi_files, "hmi.zenoh_keys")


def gateway_keys(writer_files: Mapping[int, str]) -> WriterKeys:
    """The gateway's keys: ``[gateway] writer_keys``."""
    return keys_from_files(writer_files, "gateway.writer_keys")


ACTION_SKEW_NS = 60 * 10**9  # a signed action's time this far from ours: refused


class UnauthenticatedActionError(ValueError):
    """A signed operator action that does not open: its one-line reason."""


def signed_action(
    action: dict[str, object], hmi: str, user: str, key: bytes, t_ns: int | None = None
) -> bytes:
    """An operator action as the Zenoh operator key takes it: ``{"body": TEXT, "mac":
    HEX}``, TEXT the JSON of ``{"action", "hmi", "user", "t_ns"}`` (the sender's wall
    clock, ns) and HEX its HMAC-SHA256 under the HMI's key."""
    body = json.dumps({"action": action, "hmi": hmi, "user": user, "t_ns": t_ns or time.time_ns()})
    mac = hmac.digest(key, body.encode(), "sha256").hex()
    return json.dumps({"body": body, "mac": mac}).encode()


@dataclass
class ActionGate:
    """Opens signed operator actions: the HMI's key must give the mac, its clock lie within
    ``ACTION_SKEW_NS`` of ours and above the last it sent (a replay, or a recording of an
    earlier run, is refused)."""

    keys: WriterKeys
    last_ns: dict[str, int] = field(default_factory=dict)

    def open(self, envelope: object, now_ns: int | None = None) -> tuple[object, str, str]:
        """(the action, the HMI's name, the user's) of a decoded envelope."""
        if not isinstance(envelope, dict) or set(envelope) != {"body", "mac"}:
            raise UnauthenticatedActionError("not a signed action ({body, mac}; docs/operator.md)")
        body, mac = envelope["body"], envelope["mac"]
        if not isinstance(body, str) or not isinstance(mac, str):
            raise UnauthenticatedActionError("body and mac must be strings")
        try:
            fields = json.loads(body)
        except ValueError:
            raise UnauthenticatedActionError("its body is not JSON") from None
        if not isinstance(fields, dict) or not {"action", "hmi", "user", "t_ns"} <= set(fields):
            raise UnauthenticatedActionError("its body needs action, hmi, user and t_ns")
        hmi, user, t_ns = fields["hmi"], fields["user"], fields["t_ns"]
        if not isinstance(hmi, str) or not isinstance(user, str) or type(t_ns) is not int:
            raise UnauthenticatedActionError("hmi and user must be strings, t_ns an integer")
        key = self.keys.key_for(hmi)
        if key is None:
            raise UnauthenticatedActionError(f"no key for HMI {hmi!r}")
        if not hmac.compare_digest(hmac.digest(key, body.encode(), "sha256").hex(), mac):
            raise UnauthenticatedActionError(f"a bad signature for HMI {hmi!r}")
        now = time.time_ns() if now_ns is None else now_ns
        if abs(t_ns - now) > ACTION_SKEW_NS:
            raise UnauthenticatedActionError(f"its time is {(t_ns - now) * 1e-9:+.0f} s from ours")
        if t_ns <= self.last_ns.get(hmi, -1):
            raise UnauthenticatedActionError(f"a replay (not newer than HMI {hmi!r}'s last)")
        self.last_ns[hmi] = t_ns
        return fields["action"], hmi, user


__all__ = [
    "ACTION_SKEW_NS",
    "KEY_BYTES",
    "TAG_BYTES",
    "ActionGate",
    "UnauthenticatedActionError",
    "WriterKeys",
    "authentic",
    "bench_key_path",
    "gateway_keys",
    "hmi_keys",
    "key_from_setting",
    "keys_from_files",
    "read_key_file",
    "signed",
    "signed_action",
    "signed_payload",
    "tag_of",
    "write_key_file",
]
