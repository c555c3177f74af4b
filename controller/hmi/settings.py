"""``[hmi]``: where the rig's HMI and a bench browser reach the controller.

* ``opcua`` / ``web``: serve OPC UA (:mod:`controller.hmi.opcua_server`) and the web HMI
  (:mod:`controller.hmi.web`); both off unless asked for;
* ``opcua_endpoint`` (default ``opc.tcp://127.0.0.1:4840/stickslip/``), ``web_host`` and
  ``web_port`` (127.0.0.1:8580): loopback unless ``allow_remote = true``, and never the
  wildcard address;
* ``opcua_security``: ``none`` (loopback bench) or ``sign_encrypt`` (Basic256Sha256, the
  rig's: ``opcua_certificate``, ``opcua_private_key``, and the client certificates the
  server trusts, ``opcua_trusted_clients``); an endpoint off loopback needs
  ``sign_encrypt``;
* ``users_file``: the users who may write (:mod:`controller.hmi.users`); without one
  nobody can, and anonymous clients only ever read;
* ``zenoh_keys``: the HMIs whose signed actions on Zenoh are taken, each with its key file
  (:mod:`rigkit.command_auth`; empty: the bench's shared key);
* ``units``: ``rad/s`` or ``rpm``, the unit the driller reads and writes speeds in;
* ``web_certificate`` / ``web_private_key``: serve the web HMI over HTTPS (a tablet on the
  rig network); required with ``allow_remote``.
"""

from __future__ import annotations

import ipaddress
import math
from dataclasses import dataclass
from urllib.parse import urlparse

from rigkit.settings import Settings, SettingsError, require, setting

UNITS = {"rad/s": 1.0, "rpm": 60.0 / (2.0 * math.pi)}  # factor from rad/s to the unit
SECURITY = ("none", "sign_encrypt")


def _wildcard(host: str) -> bool:
    """Every interface: an empty host, or any spelling of 0.0.0.0 or :: (``::0`` too)."""
    if not host:
        return True
    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class HmiSettings(Settings):
    SECTION = "hmi"

    opcua: bool = setting(False, help="serve OPC UA")
    web: bool = setting(False, help="serve the web HMI")
    opcua_endpoint: str = setting(
        "opc.tcp://127.0.0.1:4840/stickslip/", help="where OPC UA listens (opc.tcp://HOST:PORT/)"
    )
    opcua_security: str = setting(
        "none", choices=SECURITY, help="none (loopback bench) or sign_encrypt (Basic256Sha256)"
    )
    opcua_certificate: str = setting("", help="the server's application certificate (PEM/DER)")
    opcua_private_key: str = setting("", help="its private key")
    opcua_trusted_clients: list[str] = setting(
        help="folders of the client certificates the server trusts", factory=list
    )
    web_host: str = setting("127.0.0.1", help="where the web HMI listens")
    web_port: int = setting(8580, ge=1, le=65535, help="its port")
    web_certificate: str = setting("", help="HTTPS certificate (a tablet on the rig network)")
    web_private_key: str = setting("", help="its private key")
    users_file: str = setting("", help="who may write (controller.hmi.users); empty: nobody")
    zenoh_keys: dict[str, str] = setting(
        help="HMI name = the key file its signed actions on stickslip/operator/action are "
        "checked against (0600, stickslip writer-key FILE); empty: the bench's shared key",
        factory=dict,
    )
    units: str = setting(
        "rad/s", choices=tuple(UNITS), help="what the driller reads and writes speeds in"
    )
    allow_remote: bool = setting(False, help="listen beyond loopback (a rig's control network)")

    def validate(self) -> None:
        for name, path in self.zenoh_keys.items():
            require(bool(name.strip()), "hmi.zenoh_keys: an HMI name, got an empty one")
            require(bool(path), f"hmi.zenoh_keys.{name}: a key file, got an empty path")
        url = urlparse(self.opcua_endpoint)
        require(
            url.scheme == "opc.tcp" and url.hostname is not None,
            f"hmi.opcua_endpoint: opc.tcp://HOST:PORT/PATH, got {self.opcua_endpoint!r}",
        )
        try:
            port = url.port
        except ValueError as exc:
            raise SettingsError(f"hmi.opcua_endpoint: {exc}") from None
        require(port is not None, f"hmi.opcua_endpoint: give a port, got {self.opcua_endpoint!r}")
        for name, host in (("opcua_endpoint", url.hostname or ""), ("web_host", self.web_host)):
            require(not _wildcard(host), f"hmi.{name}: not the wildcard address {host!r}")
            require(
                _loopback(host) or self.allow_remote,
                f"hmi.{name}: {host!r} is not loopback; set hmi.allow_remote = true on a rig",
            )
        if self.opcua_security == "sign_encrypt" or not _loopback(url.hostname or ""):
            require(
                self.opcua_security == "sign_encrypt",
                "hmi.opcua_security: an endpoint off loopback needs sign_encrypt",
            )
            require(
                bool(self.opcua_certificate and self.opcua_private_key),
                "hmi.opcua_security = sign_encrypt needs opcua_certificate and opcua_private_key",
            )
        if not _loopback(self.web_host):
            require(
                bool(self.web_certificate and self.web_private_key),
                "hmi.web_host off loopback needs web_certificate and web_private_key (HTTPS)",
            )

    @property
    def unit_factor(self) -> float:
        return UNITS[self.units]
