"""Transports as small plugins: a channel sends and receives one kind of item.

Every channel has ``send(item)``, ``recv(timeout) -> item | None`` and ``close()`` and is
a context manager.  Implementations:

* :class:`ZenohChannel` (bytes on one key expression) over a :class:`ZenohSession`
  configured for loopback only: no multicast or gossip scouting, explicit
  ``tcp/127.0.0.1:PORT`` endpoints;
* :class:`CanChannel` (:class:`~controller.wire.CanFrame`) over python-can: ``remote``
  through a python-can-remote server here, ``socketcan`` on a rig, ``virtual`` in unit
  tests; it reconnects when the bus or its server goes away;
* :class:`InMemoryChannel`, a real in-process backend;
* :class:`FaultInjector`, a wrapper that drops, duplicates, reorders and corrupts.

Channels are chosen by name from config through :func:`open_can_channel` and
:class:`ZenohSession`.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import queue
import random
import time
from collections import deque
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Generic, Protocol, TypeVar

from controller.wire import CanFrame

log = logging.getLogger(__name__)

T = TypeVar("T")


class Channel(Protocol[T]):
    def send(self, item: T) -> None: ...

    def recv(self, timeout: float | None = 0.0) -> T | None: ...

    def close(self) -> None: ...


class _ContextChannel(Generic[T]):
    def __enter__(self) -> _ContextChannel[T]:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:  # pragma: no cover - overridden
        pass


class TransportConfigError(ValueError):
    """A transport setting that would break the loopback-only rule or cannot work."""


def require_loopback_endpoint(endpoint: str) -> str:
    """``tcp/127.0.0.1:PORT`` (or [::1]); anything else is refused."""
    try:
        proto, rest = endpoint.split("/", 1)
        host, port = rest.rsplit(":", 1)
        host = host.strip("[]")
        if proto not in ("tcp", "udp") or not (0 < int(port) < 65536):
            raise ValueError
        if not ipaddress.ip_address(host).is_loopback:
            raise TransportConfigError(
                f"endpoint {endpoint!r}: only loopback addresses are allowed"
            )
    except TransportConfigError:
        raise
    except ValueError:
        raise TransportConfigError(f"endpoint {endpoint!r}: expected tcp/127.0.0.1:PORT") from None
    return endpoint


class InMemoryChannel(_ContextChannel[T]):
    """A FIFO shared by the two ends of an in-process link."""

    def __init__(self, capacity: int = 100_000):
        self._items: deque[T] = deque(maxlen=capacity)
        self.closed = False

    def send(self, item: T) -> None:
        if self.closed:
            raise ConnectionError("channel closed")
        self._items.append(item)

    def recv(self, timeout: float | None = 0.0) -> T | None:
        return self._items.popleft() if self._items else None

    def close(self) -> None:
        self.closed = True


class ZenohSession:
    """One Zenoh session that listens and/or connects to explicit endpoints; never scouts.

    Endpoints must be on loopback unless ``allow_remote`` is set, which only a rig's own
    config does (a Zenoh router on the rig network, ``mode = "client"``).
    """

    def __init__(
        self,
        listen: list[str] | None = None,
        connect: list[str] | None = None,
        mode: str = "peer",
        allow_remote: bool = False,
    ):
        import zenoh

        if mode not in ("peer", "client"):
            raise TransportConfigError(f"zenoh.mode: 'peer' or 'client', got {mode!r}")
        check = (lambda e: e) if allow_remote else require_loopback_endpoint
        listen = [check(e) for e in (listen or [])]
        connect = [check(e) for e in (connect or [])]
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/gossip/enabled", "false")
        conf.insert_json5("listen/endpoints", json.dumps(listen))
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        self._zenoh = zenoh
        self.session = zenoh.open(conf)

    def channel(
        self, key: str, publish: bool = True, subscribe: bool = True, capacity: int = 100_000
    ) -> ZenohChannel:
        return ZenohChannel(self, key, publish, subscribe, capacity)

    def close(self) -> None:
        try:
            self.session.close()
        except Exception:  # a session whose peer died may already be gone
            log.debug("zenoh session close failed", exc_info=True)


class ZenohChannel(_ContextChannel[bytes]):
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


@dataclass(frozen=True)
class CanSettings:
    """``interface`` is a python-can interface name; ``channel`` its channel."""

    interface: str = "remote"
    channel: str = "ws://127.0.0.1:54701/"
    reconnect_interval_s: float = 0.5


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


class CanChannel(_ContextChannel[CanFrame]):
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


@dataclass(frozen=True)
class FaultSettings:
    """Link faults, each a probability per item (seeded, reproducible)."""

    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("drop", "duplicate", "reorder", "corrupt"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise TransportConfigError(f"faults.{name}: a probability in [0, 1], got {p}")

    def any(self) -> bool:
        return any(p > 0.0 for p in (self.drop, self.duplicate, self.reorder, self.corrupt))


class CountingChannel(_ContextChannel[T]):
    """Counts what really went onto the wire (lockstep tells the peer how many to wait for)."""

    def __init__(self, inner: Any):
        self.inner = inner
        self.sent = 0

    def send(self, item: T) -> None:
        self.inner.send(item)
        self.sent += 1

    def recv(self, timeout: float | None = 0.0) -> T | None:
        result: T | None = self.inner.recv(timeout)
        return result

    def close(self) -> None:
        self.inner.close()


class FaultInjector(_ContextChannel[T]):
    """Wraps a channel's send side: drop, duplicate, hold back one item (reorder), flip bytes."""

    def __init__(self, inner: Any, faults: FaultSettings):
        self.inner = inner
        self.faults = faults
        self._rng = random.Random(faults.seed)
        self._held: T | None = None
        self.counts = {"dropped": 0, "duplicated": 0, "reordered": 0, "corrupted": 0}

    def _corrupt(self, item: T) -> T:
        if isinstance(item, bytes | bytearray):
            data = bytearray(item)
        elif isinstance(item, CanFrame):
            data = bytearray(item.data)
        else:
            return item
        if data:
            i = self._rng.randrange(len(data))
            data[i] ^= 1 << self._rng.randrange(8)
        if isinstance(item, CanFrame):
            return CanFrame(item.arbitration_id, bytes(data))  # type: ignore[return-value]
        return bytes(data)  # type: ignore[return-value]

    def send(self, item: T) -> None:
        f, rng = self.faults, self._rng
        if rng.random() < f.drop:
            self.counts["dropped"] += 1
            return
        if rng.random() < f.corrupt:
            item = self._corrupt(item)
            self.counts["corrupted"] += 1
        if self._held is None and rng.random() < f.reorder:
            self._held = item
            self.counts["reordered"] += 1
            return
        self.inner.send(item)
        if self._held is not None:
            self.inner.send(self._held)
            self._held = None
        if rng.random() < f.duplicate:
            self.inner.send(item)
            self.counts["duplicated"] += 1

    def recv(self, timeout: float | None = 0.0) -> T | None:
        result: T | None = self.inner.recv(timeout)
        return result

    def close(self) -> None:
        self.inner.close()


def open_can_channel(settings: CanSettings, faults: FaultSettings | None = None) -> Any:
    channel: Any = CanChannel(settings)
    if faults is not None and faults.any():
        channel = FaultInjector(channel, faults)
    return channel
