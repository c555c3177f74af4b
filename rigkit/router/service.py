"""``stickslip-router``: the rig's Zenoh router, the one place access control is enforced.

Every service of a rig deployment is a client of this router over mutual TLS (see
``deploy/config/*-rig.toml`` and ``deploy/bench-ca.sh``); the router admits each by its
certificate and applies the ``[access]`` roles of :mod:`rigkit.router.access`.
Every put the roles refuse, and every refusal and change of writer at the top drive, is
a line of its log naming the certificate identity behind it (:mod:`rigkit.router.audit`).
READY on stdout / READY=1 once listening; SIGTERM stops it.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from rigkit.process.entry import service_main
from rigkit.process.notify import Notifier
from rigkit.router.access import AccessSettings, access_control
from rigkit.router.audit_log import AuditLog
from rigkit.settings import Settings, require
from rigkit.transport.zenoh import ZenohSession, ZenohSettings


def _router_zenoh() -> ZenohSettings:
    return ZenohSettings(mode="router", listen=["tcp/127.0.0.1:7447"], connect=[])


@dataclass(frozen=True)
class RouterConfig(Settings):
    zenoh: ZenohSettings = field(default_factory=_router_zenoh)
    access: AccessSettings = field(default_factory=AccessSettings)

    def validate(self) -> None:
        require(self.zenoh.mode == "router", "zenoh.mode: the router runs in mode 'router'")
        require(
            not self.access.enabled or self.zenoh.tls.enabled,
            "access.enabled: identities are certificate names; set [zenoh.tls] (or set "
            "access.enabled = false on a single host's loopback)",
        )


def run(config: RouterConfig, stop: threading.Event) -> dict[str, Any]:
    access = access_control(config.access) if config.access.enabled else None
    audit = AuditLog() if access is not None and config.access.audit else None
    try:
        session = ZenohSession(config.zenoh, access)
    except BaseException:
        if audit is not None:
            audit.close()
        raise
    if audit is not None:
        audit.watch_lease(session.session)
    notifier = Notifier()
    try:
        notifier.ready(f"routing on {', '.join(config.zenoh.listen)}")
        print("READY", flush=True)
        while not stop.wait(0.2):
            notifier.watchdog_if_due()
    finally:
        notifier.stopping()
        session.close()
        if audit is not None:
            audit.close()
        notifier.close()
    return {}


def main(argv: Sequence[str] | None = None) -> int:
    return service_main("stickslip-router", __doc__, RouterConfig, run, argv)
