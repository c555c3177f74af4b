"""CAN backend over python-can: ``remote`` through a python-can-remote server here,
``socketcan`` on a rig, ``virtual`` in unit tests; it reconnects when the bus or its server
goes away.  :class:`CanSettings` is the ``[can]`` table of both services.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

from rigkit.settings import Settings, require, setting
from rigkit.transport.channel import (
    ContextChannel,
    TransportConfigError,
    require_loopback_endpoint,
)
from rigkit.wire import CanFrame

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CanSettings(Settings):
    """``interface`` is a python-can interface name; ``channel`` its channel."""

    SECTION = "can"

    interface: str = setting(
        "remote", help="python-can interface: remote (python-can-remote), socketcan, virtual"
    )
    channel: str = setting(
        "ws://127.0.0.1:54701/", help="its channel: ws://127.0.0.1:PORT/ (remote), can0 ..."
    )
    reconnect_interval_s: float = setting(
        0.5, unit="s", ge=0.01, le=3600.0, help="a lost bus is reopened this often"
    )

    def validate(self) -> None:
        import can.interfaces

        _check_can_settings(self)
        valid = sorted(set(can.interfaces.VALID_INTERFACES) - {"udp_multicast"})
        require(
            self.interface in valid,
            f"can.interface: one of {', '.join(valid)}; got {self.interface!r}",
        )


def _check_can_settings(settings: CanSettings) -> None:
    if settings.interface == "udp_multicast":
        raise TransportConfigError("can.interface: udp_multicast is not allowed (multicast)")
    if settings.interface == "remote":
        url = settings.channel
        if not url.startswith("ws://"):
            raise TransportConfigError(f"can.channel {url!r}: expected ws://127.0.0.1:PORT/")
        host_port = url[len("ws://") :].split("/", 1)[0]
        host, _, port = host_port.rpartition(":")
        require_loopback_endpoint(f"tcp/{host}:{port}")


class CanChannel(ContextChannel[CanFrame]):
    """CAN frames over python-can; a lost bus is reopened every ``reconnect_interval_s``."""

    def __init__(self, settings: CanSettings, receive_own: bool = False):
        _check_can_settings(settings)
        self.settings = settings
        self._receive_own = receive_own
        self._bus: Any = None
        self._next_attempt = 0.0
        self.reconnects = 0
        self.send_failures = 0
        self._connect()

    @property
    def connected(self) -> bool:
        return self._bus is not None

    def _connect(self) -> None:
        import can

        now = time.monotonic()
        if now < self._next_attempt:
            return
        self._next_attempt = now + self.settings.reconnect_interval_s
        try:
            kwargs: dict[str, Any] = {}
            if self.settings.interface == "virtual":
                kwargs["receive_own_messages"] = self._receive_own
            self._bus = can.Bus(
                interface=self.settings.interface, channel=self.settings.channel, **kwargs
            )
            self.reconnects += 1
        except Exception as exc:
            log.warning("CAN bus %s unavailable: %s", self.settings.channel, exc)
            self._bus = None

    def _lost(self, exc: BaseException) -> None:
        log.warning("CAN bus lost: %s", exc)
        bus, self._bus = self._bus, None
        try:
            bus.shutdown()
        except Exception:
            log.debug("CAN shutdown after loss failed", exc_info=True)

    def send(self, item: CanFrame) -> None:
        import can

        if self._bus is None:
            self._connect()
        if self._bus is None:
            self.send_failures += 1
            return
        try:
            self._bus.send(
                can.Message(
                    arbitration_id=item.arbitration_id,
                    data=item.data,
                    is_extended_id=item.arbitration_id > 0x7FF,
                )
            )
        except Exception as exc:
            self.send_failures += 1
            self._lost(exc)

    def recv(self, timeout: float | None = 0.0) -> CanFrame | None:
        if self._bus is None:
            self._connect()
            if self._bus is None:
                return None
        try:
            msg = self._bus.recv(timeout)
        except Exception as exc:
            self._lost(exc)
            return None
        if msg is None or msg.is_error_frame or msg.is_remote_frame:
            return None
        return CanFrame(int(msg.arbitration_id), bytes(msg.data))

    def close(self) -> None:
        if self._bus is not None:
            try:
                self._bus.shutdown()
            except Exception:
                log.debug("CAN shutdown failed", exc_info=True)
            self._bus = None
