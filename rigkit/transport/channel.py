"""The channel seam: a channel sends and receives one kind of item.

Every channel has ``send(item)``, ``recv(timeout) -> item | None`` and ``close()`` and is
a context manager (:class:`Channel`).  Here: the protocol, :class:`InMemoryChannel` (a
real in-process backend), :class:`CountingChannel` (what really went onto the wire) and
the loopback rule for endpoints.  The backends are :mod:`rigkit.transport.zenoh` and
:mod:`rigkit.transport.can`, the fault injector :mod:`rigkit.transport.faults`, and
the MWD links by name :mod:`rigkit.transport.links`.
"""

from __future__ import annotations

import ipaddress
from collections import deque
from types import TracebackType
from typing import Generic, Protocol, TypeVar

from rigkit.settings import SettingsError

T = TypeVar("T")
C = TypeVar("C", bound="Closes")


class Channel(Protocol[T]):
    def send(self, item: T) -> None: ...

    def recv(self, timeout: float | None = 0.0) -> T | None: ...

    def close(self) -> None: ...


class Closes:
    """``with`` closes it, whatever happens inside."""

    def __enter__(self: C) -> C:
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


class ContextChannel(Closes, Generic[T]):
    """The base of the channels here: a context manager that closes the channel."""


class TransportConfigError(SettingsError):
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


class InMemoryChannel(ContextChannel[T]):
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


class CountingChannel(ContextChannel[T]):
    """Counts what really went onto the wire (lockstep tells the peer how many to wait for)."""

    def __init__(self, inner: Channel[T]):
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
