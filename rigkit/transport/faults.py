"""A fault-injecting wrapper for any channel: drop, duplicate, reorder, corrupt (seeded)."""

from __future__ import annotations

import random
from dataclasses import dataclass

from rigkit.settings import MAX_SEED, Settings, setting
from rigkit.transport.channel import Channel, ContextChannel, T
from rigkit.wire import CanFrame


@dataclass(frozen=True)
class FaultSettings(Settings):
    """Link faults, each a probability per item (seeded, reproducible)."""

    SECTION = "faults"

    drop: float = setting(0.0, ge=0.0, le=1.0, help="probability that an item is lost")
    duplicate: float = setting(0.0, ge=0.0, le=1.0, help="probability that it is sent twice")
    reorder: float = setting(0.0, ge=0.0, le=1.0, help="probability that it is held back one")
    corrupt: float = setting(0.0, ge=0.0, le=1.0, help="probability that bytes are flipped")
    seed: int = setting(0, ge=0, le=MAX_SEED, help="seed of the draws")

    def any(self) -> bool:
        return any(p > 0.0 for p in (self.drop, self.duplicate, self.reorder, self.corrupt))


class FaultInjector(ContextChannel[T]):
    """Wraps a channel's send side: drop, duplicate, hold back one item (reorder), flip bytes."""

    def __init__(self, inner: Channel[T], faults: FaultSettings):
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
