"""Who may do what on the rig's Zenoh network: roles by certificate common name, turned
into the router's access-control policy (Zenoh 1.x ``access_control``).

Default deny.  The router admits, from a client whose certificate (signed by the rig's
CA, checked by mutual TLS) carries one of the role's common names:

* ``controllers``: put the top-drive command, the WOB command to the drawworks, the MWD
  clock probes and the operator status;
* ``operators`` (the rig's HMI): put operator actions (setpoint, engage, law,
  acknowledge), which only the controller reads;
* ``plants`` (the plant emulator, or the top-drive, drawworks and MWD gateway on a rig):
  put the measurements, the surface signals, the drive's lease, the drawworks' status and
  the lockstep clock;
* every role, ``readers`` too (an HMI, a review station): subscribe to ``stickslip/**``
  and receive what is published there.

Nothing else passes the router; a client with no certificate does not connect at all.
The policy holds only if no peer can go around the router: clients, scouting off,
static endpoints (what :mod:`rigkit.transport.zenoh` enforces).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rigkit.settings import Settings, require, setting
from rigkit.wire import (
    KEY_CLOCK,
    KEY_COMMAND,
    KEY_DRAWWORKS,
    KEY_LEASE,
    KEY_MWD,
    KEY_MWD_PROBE,
    KEY_OPERATOR,
    KEY_PREFIX,
    KEY_STATUS,
    KEY_SURFACE,
    KEY_WOB_COMMAND,
)

CONTROLLER_KEYS = (KEY_COMMAND, KEY_WOB_COMMAND, KEY_MWD_PROBE, KEY_STATUS)
OPERATOR_KEYS = (KEY_OPERATOR,)
PLANT_KEYS = (KEY_MWD, KEY_SURFACE, KEY_LEASE, KEY_DRAWWORKS, KEY_CLOCK)
EVERYTHING = f"{KEY_PREFIX}/**"


@dataclass(frozen=True)
class AccessSettings(Settings):
    """The router's ``[access]`` table: certificate common names per role."""

    SECTION = "access"

    enabled: bool = setting(True, help="enforce the roles (needs [zenoh.tls])")
    audit: bool = setting(
        True,
        help="log every refused put, and every refusal and change of writer at the top "
        "drive, with the certificate identity behind it (when the roles are enforced)",
    )
    controllers: list[str] = setting(
        help="common names that may command the top drive", factory=lambda: ["controller"]
    )
    plants: list[str] = setting(
        help="common names that may publish the plant's keys", factory=lambda: ["plant"]
    )
    operators: list[str] = setting(
        help="common names that may send operator actions", factory=lambda: ["hmi"]
    )
    readers: list[str] = setting(help="common names that may only read", factory=lambda: ["review"])

    def validate(self) -> None:
        roles = {
            "controllers": self.controllers,
            "plants": self.plants,
            "operators": self.operators,
            "readers": self.readers,
        }
        seen: dict[str, str] = {}
        for role, names in roles.items():
            for name in names:
                require(bool(name.strip()), f"access.{role}: an empty common name")
                require(
                    name not in seen,
                    f"access.{role}: {name!r} is already one of access.{seen.get(name)}",
                )
                seen[name] = role


def access_control(settings: AccessSettings) -> dict[str, Any]:
    """The ``access_control`` section of the router's Zenoh config."""
    rules = [
        _rule("controllers-put", ["put"], ["ingress"], CONTROLLER_KEYS),
        _rule("plants-put", ["put"], ["ingress"], PLANT_KEYS),
        _rule("operators-put", ["put"], ["ingress"], OPERATOR_KEYS),
        _rule("subscribe", ["declare_subscriber"], ["ingress", "egress"], (EVERYTHING,)),
        _rule("deliver", ["put"], ["egress"], (EVERYTHING,)),
    ]
    roles = {
        "controllers": settings.controllers,
        "plants": settings.plants,
        "operators": settings.operators,
        "readers": settings.readers,
    }
    # a subject without common names would match every client: roles left empty are left out
    subjects: list[dict[str, Any]] = [
        {"id": r, "cert_common_names": list(n)} for r, n in roles.items() if n
    ]
    present = {r for r, n in roles.items() if n}
    everyone = sorted(present)
    policies: list[dict[str, Any]] = [
        {"id": f"{role}-publish", "rules": [rule], "subjects": [role]}
        for role, rule in (
            ("controllers", "controllers-put"),
            ("plants", "plants-put"),
            ("operators", "operators-put"),
        )
        if role in present
    ]
    if everyone:
        policies.append({"id": "read", "rules": ["subscribe", "deliver"], "subjects": everyone})
    return {
        "enabled": settings.enabled,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _rule(
    rule_id: str, messages: list[str], flows: list[str], keys: tuple[str, ...]
) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "messages": messages,
        "flows": flows,
        "key_exprs": list(keys),
    }
