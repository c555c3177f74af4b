"""Zenoh backend: bytes on one key expression, over a session that never scouts.

Loopback only unless ``allow_remote``: no multicast or gossip scouting, explicit
``tcp/127.0.0.1:PORT`` endpoints.  :class:`ZenohSettings` is the ``[zenoh]`` table of both
services.
"""

from __future__ import annotations

import json
import logging
import queue
from dataclasses import dataclass, field
from typing import Any

from controller.transport.channel import (
    ContextChannel,
    TransportConfigError,
    require_loopback_endpoint,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ZenohSettings:
    """Explicit endpoints, no scouting.  Non-loopback endpoints need ``allow_remote``
    (a rig whose Zenoh router is on the rig network); defaults and tests stay on loopback."""

    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    mode: str = "peer"
    allow_remote: bool = False


class ZenohSession:
    """One Zenoh session that listens and/or connects to explicit endpoints; never scouts.

    Endpoints must be on loopback unless ``allow_remote`` is set, which only a rig's own
    config does (a Zenoh router on the rig network, ``mode = "client"``).
    """

    def __init__(self, settings: ZenohSettings):
        import zenoh

        listen, connect = settings.listen, settings.connect
        mode, allow_remote = settings.mode, settings.allow_remote

        if mode not in ("peer", "client"):
            raise TransportConfigError(f"zenoh.mode: 'peer' or 'client', got {mode!r}")
        check = (lambda e: e) if allow_remote else require_loopback_endpoint
        listen = [check(e) for e in listen]
        connect = [check(e) for e in connect]
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        conf.insert_json5("listen/endpoints", json.dumps(listen))
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        self._zenoh = zenoh
        try:
            self.session = zenoh.open(conf)
        except zenoh.ZError as exc:
            text = str(exc)
            reason = "address already in use" if "already in use" in text else text.split(" at ")[0]
            raise TransportConfigError(
                f"zenoh: cannot open the session on {listen or connect}: {reason}"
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
