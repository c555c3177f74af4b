"""Who may command the controller from an HMI: ``hmi.users_file``, a TOML list of users
with a role and a salted PBKDF2-SHA256 password hash (never the password)::

    [[user]]
    name = "driller"
    role = "operator"      # operator: reads and writes; viewer: reads only
    password = "pbkdf2_sha256$200000$<salt hex>$<hash hex>"

Make an entry with ``python -m controller.hmi.users NAME [--role viewer]`` (it asks for
the password, or reads it from stdin, and prints the table to add).
"""

from __future__ import annotations

import argparse
import getpass
import hashlib
import hmac
import secrets
import sys
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rigkit.settings import SettingsError, require

ROLES = ("operator", "viewer")
SCHEME = "pbkdf2_sha256"
ITERATIONS = 200_000


def hash_password(password: str, iterations: int = ITERATIONS) -> str:
    salt = secrets.token_bytes(16)
    digest = hashlib.pbkdf2_hmac("sha256", password.encode(), salt, iterations)
    return f"{SCHEME}${iterations}${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str) -> bool:
    try:
        scheme, iterations, salt, digest = stored.split("$")
        if scheme != SCHEME:
            return False
        computed = hashlib.pbkdf2_hmac(
            "sha256", password.encode(), bytes.fromhex(salt), int(iterations)
        )
    except ValueError:
        return False
    return hmac.compare_digest(computed.hex(), digest)


@dataclass(frozen=True)
class User:
    name: str
    role: str

    @property
    def may_write(self) -> bool:
        return self.role == "operator"


class Users:
    """The users file, read once at start; an empty one admits nobody."""

    def __init__(self, entries: dict[str, tuple[str, str]] | None = None):
        self._entries = entries or {}  # name: (role, hash)

    @classmethod
    def load(cls, path: str) -> Users:
        if not path:
            return cls()
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise SettingsError(f"hmi.users_file {path}: {exc}") from None
        entries: dict[str, tuple[str, str]] = {}
        for i, entry in enumerate(data.get("user", [])):
            where = f"hmi.users_file {path}: user {i + 1}"
            require(isinstance(entry, dict), f"{where}: a table")
            name, role, stored = entry.get("name"), entry.get("role"), entry.get("password")
            require(isinstance(name, str) and bool(name), f"{where}: a name")
            require(role in ROLES, f"{where}: role one of {list(ROLES)}, got {role!r}")
            require(
                isinstance(stored, str) and stored.startswith(SCHEME + "$"),
                f"{where}: password must be a {SCHEME} hash (python -m controller.hmi.users)",
            )
            require(name not in entries, f"{where}: {name!r} twice")
            entries[str(name)] = (str(role), str(stored))
        return cls(entries)

    def authenticate(self, name: str | None, password: str | None) -> User | None:
        """The user, if the name is known and the password matches; else None."""
        if not name or password is None or name not in self._entries:
            return None
        role, stored = self._entries[name]
        return User(name, role) if verify_password(password, stored) else None


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Print a users-file entry for the HMI.")
    parser.add_argument("name")
    parser.add_argument("--role", choices=ROLES, default="operator")
    args = parser.parse_args(argv)
    if sys.stdin.isatty():
        password = getpass.getpass(f"password for {args.name}: ")
    else:
        password = sys.stdin.readline().rstrip("\n")
    if not password:
        print("an empty password is refused", file=sys.stderr)
        return 2
    print(f'[[user]]\nname = "{args.name}"\nrole = "{args.role}"')
    print(f'password = "{hash_password(password)}"')
    return 0


if __name__ == "__main__":
    sys.exit(main())
