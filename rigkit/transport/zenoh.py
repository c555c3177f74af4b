"""Zenoh backend: bytes on one key expression, over a session that never scouts.

Loopback only unless ``allow_remote``, and then mutual TLS only: no multicast or gossip
scouting, explicit endpoints.  :class:`ZenohSettings` is the ``[zenoh]`` table of both
services.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import queue
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rigkit.settings import Settings, require, setting
from rigkit.transport.channel import ContextChannel, TransportConfigError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TlsSettings(Settings):
    """``[zenoh.tls]``: the service's certificate, key and the CA it trusts (PEM paths).
    With them the session speaks TLS with mutual authentication: it shows its own
    certificate (its common name is its identity in the router's access control) and
    accepts only peers whose certificate the CA signed."""

    SECTION = "zenoh.tls"

    root_ca: str = setting("", help="PEM file of the CA whose signature a peer must show")
    certificate: str = setting("", help="PEM file of this service's certificate")
    private_key: str = setting("", help="PEM file of its private key")

    @property
    def enabled(self) -> bool:
        return bool(self.root_ca)

    def validate(self) -> None:
        given = [bool(self.root_ca), bool(self.certificate), bool(self.private_key)]
        require(
            all(given) or not any(given),
            "zenoh.tls: root_ca, certificate and private_key go together (mutual TLS)",
        )
        for key in ("root_ca", "certificate", "private_key"):
            path = getattr(self, key)
            require(
                not path or Path(path).is_file(),
                f"zenoh.tls.{key}: no such file {path!r}",
            )


@dataclass(frozen=True)
class ZenohSettings(Settings):
    """Explicit endpoints, no scouting.  On loopback plain TCP is allowed (one host, the
    defaults and the tests).  Any other address needs ``allow_remote`` and a ``tls/``
    endpoint with ``[zenoh.tls]`` set: beyond one host every link is mutually
    authenticated.  No endpoint may be a wildcard (0.0.0.0, ::).  ``mode`` is ``peer``
    (one host), ``client`` (behind the rig's router) or ``router`` (the rig's router, which
    alone enforces ``access``, see :mod:`rigkit.router.access`)."""

    SECTION = "zenoh"

    listen: list[str] = setting(
        help="endpoints this session listens on (tcp/127.0.0.1:PORT)", factory=list
    )
    connect: list[str] = setting(
        help="endpoints this session connects to", factory=lambda: ["tcp/127.0.0.1:7447"]
    )
    mode: str = setting("peer", choices=("peer", "client", "router"), help="peer, client or router")
    allow_remote: bool = setting(
        False, help="endpoints beyond loopback (then tls/ endpoints with [zenoh.tls] only)"
    )
    tls: TlsSettings = field(default_factory=TlsSettings)

    def validate(self) -> None:
        for key in ("listen", "connect"):
            for endpoint in getattr(self, key):
                check_endpoint(f"zenoh.{key}", endpoint, self.allow_remote, self.tls.enabled)


MODES = ("peer", "client", "router")


def check_endpoint(key: str, endpoint: str, allow_remote: bool, tls: bool) -> str:
    """Loopback ``tcp/`` or ``tls/``; another address only with ``allow_remote`` over TLS;
    never a wildcard address."""
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.rpartition(":")
    try:
        address = ipaddress.ip_address(host.strip("[]"))
        number = int(port)
    except ValueError:
        raise TransportConfigError(
            f"{key}: {endpoint!r}: expected tcp/ADDRESS:PORT or tls/ADDRESS:PORT"
        ) from None
    require(proto in ("tcp", "tls"), f"{key}: {endpoint!r}: the protocol is tcp or tls")
    require(0 < number < 65536, f"{key}: {endpoint!r}: port out of range")
    require(proto != "tls" or tls, f"{key}: {endpoint!r}: a tls endpoint needs [zenoh.tls]")
    if address.is_unspecified:
        raise TransportConfigError(f"{key}: {endpoint!r}: no wildcard address, name one")
    if address.is_loopback:
        return endpoint
    if not allow_remote:
        raise TransportConfigError(
            f"{key}: {endpoint!r}: only loopback addresses unless zenoh.allow_remote is set"
        )
    if proto != "tls":
        raise TransportConfigError(
            f"{key}: {endpoint!r}: beyond loopback only tls/ (mutual TLS, see [zenoh.tls])"
        )
    return endpoint


def zenoh_config(settings: ZenohSettings, access: dict[str, Any] | None = None) -> Any:
    """The zenoh.Config of a session: explicit endpoints, no scouting, TLS when set, the
    router's access control when given (a router only)."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(settings.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(settings.listen))
    conf.insert_json5("connect/endpoints", json.dumps(settings.connect))
    tls = settings.tls
    if tls.enabled:
        keys = {
            "root_ca_certificate": tls.root_ca,
            "enable_mtls": True,
            "verify_name_on_connect": True,
        }
        if settings.listen:
            keys.update(listen_certificate=tls.certificate, listen_private_key=tls.private_key)
        if settings.connect:
            keys.update(connect_certificate=tls.certificate, connect_private_key=tls.private_key)
        conf.insert_json5("transport/link/tls", json.dumps(keys))
    if access is not None:
        conf.insert_json5("access_control", json.dumps(access))
    return conf


class ZenohSession:
    """One Zenoh session on explicit endpoints that never scouts (see :class:`ZenohSettings`)."""

    def __init__(self, settings: ZenohSettings, access: dict[str, Any] | None = None):
        import zenoh

        self._zenoh = zenoh
        conf = zenoh_config(settings, access)
        try:
            self.session = zenoh.open(conf)
        except zenoh.ZError as exc:
            text = str(exc)
            reason = "address already in use" if "already in use" in text else text.split(" at ")[0]
            endpoints = settings.listen or settings.connect
            raise TransportConfigError(
                f"zenoh: cannot open the session on {endpoints}: {reason}"
            ) from None

    def channel(
        self, key: str, publish: bool = True, subscribe: bool = True, capacity: int = 100_000
    ) -> ZenohChannel:
        return ZenohChannel(self, key, publish, subscribe, capacity)

    def close(self) -> None:
        try:
            self.session.close()
        except Exception:  # a session whose peer died may already be gone
            log.debug("zenoh session close failed", exc_info=True)


class ZenohChannel(ContextChannel[bytes]):
    """Bytes on one key expression; received samples wait in a bounded queue."""

    def __init__(
        self, session: ZenohSession, key: str, publish: bool, subscribe: bool, capacity: int
    ):
        self._queue: queue.Queue[bytes] = queue.Queue(maxsize=capacity)
        self.dropped_full = 0
        self._publisher = session.session.declare_publisher(key) if publish else None
        self._subscriber = (
            session.session.declare_subscriber(key, self._on_sample) if subscribe else None
        )

    def _on_sample(self, sample: Any) -> None:
        try:
            self._queue.put_nowait(sample.payload.to_bytes())
        except queue.Full:
            self.dropped_full += 1

    def send(self, item: bytes) -> None:
        if self._publisher is None:
            raise TransportConfigError("this channel does not publish")
        self._publisher.put(item)

    def recv(self, timeout: float | None = 0.0) -> bytes | None:
        try:
            if timeout is None:
                return self._queue.get()
            if timeout <= 0.0:
                return self._queue.get_nowait()
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        for entity in (self._publisher, self._subscriber):
            if entity is not None:
                try:
                    entity.undeclare()
                except Exception:
                    log.debug("zenoh undeclare failed", exc_info=True)
