"""The MWD links by name (:data:`LINKS`): how bit-speed samples travel from the tool.

A link knows its channel (opened from the services' shared ``[can]`` / ``[zenoh]`` tables)
and its codec: the plant's tool encodes a :class:`~controller.wire.BitMeasurement` into the
link's items, the controller decodes each item into a :class:`~controller.wire.BitReading`
(or :class:`~controller.wire.DecodedLoads`, which the law does not use).  Neither service
names a link: both look up ``[mwd] transport`` here.

* ``can``: the DBC frames of ``controller/mwd.dbc`` (bit speed every sample, loads every
  ``loads_every``-th), microsecond timestamps modulo 2^32 unwrapped near the arrival time;
* ``zenoh``: the ``BitMeasurement`` struct on :data:`~controller.wire.KEY_MWD`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from controller.transport.can import CanChannel, CanSettings
from controller.transport.channel import Channel
from controller.transport.zenoh import ZenohSession
from controller.wire import (
    KEY_MWD,
    MWD_STATUS_OK,
    BitMeasurement,
    BitReading,
    CanFrame,
    DecodedBitSpeed,
    DecodedLoads,
    NonFiniteValueError,
    decode_mwd_frame,
    encode_mwd_frames,
    unwrap_timestamp_us,
)


@dataclass(frozen=True)
class LinkEnds:
    """What a link may open its channel on: the services' ``[can]`` and Zenoh session."""

    can: CanSettings
    zenoh: ZenohSession | None


@dataclass(frozen=True)
class MwdLink:
    name: str
    open: Callable[[LinkEnds, bool], Channel[Any]]  # (ends, sending) -> channel
    encode: Callable[[BitMeasurement, bool], list[Any]]  # (sample, with loads) -> items
    decode: Callable[[Any, int], BitReading | DecodedLoads]  # (item, arrival ns); WireError


def _open_can(ends: LinkEnds, sending: bool) -> Channel[Any]:
    return CanChannel(ends.can)


def _encode_can(m: BitMeasurement, with_loads: bool) -> list[Any]:
    frames = encode_mwd_frames(m)
    return frames if with_loads else frames[:1]


def _decode_can(item: Any, arrival_ns: int) -> BitReading | DecodedLoads:
    decoded = decode_mwd_frame(item if isinstance(item, CanFrame) else CanFrame(-1, b""))
    if isinstance(decoded, DecodedBitSpeed):
        t_ns = unwrap_timestamp_us(decoded.timestamp_us, arrival_ns)
        return BitReading(t_ns, decoded.seq, decoded.bit_speed, decoded.status)
    return decoded


def _open_zenoh(ends: LinkEnds, sending: bool) -> Channel[Any]:
    if ends.zenoh is None:
        raise ValueError("the zenoh MWD link needs a Zenoh session")
    return ends.zenoh.channel(KEY_MWD, publish=sending, subscribe=not sending)


def _encode_zenoh(m: BitMeasurement, with_loads: bool) -> list[Any]:
    return [m.encode()]


def _decode_zenoh(item: Any, arrival_ns: int) -> BitReading | DecodedLoads:
    try:
        m = BitMeasurement.decode(bytes(item))
    except NonFiniteValueError:
        return BitReading(arrival_ns, -1, math.nan, MWD_STATUS_OK)
    return BitReading(m.t_ns, m.seq, m.bit_speed, MWD_STATUS_OK)


LINKS: dict[str, MwdLink] = {
    "can": MwdLink("can", _open_can, _encode_can, _decode_can),
    "zenoh": MwdLink("zenoh", _open_zenoh, _encode_zenoh, _decode_zenoh),
}


def mwd_link(name: str) -> MwdLink:
    try:
        return LINKS[name]
    except KeyError:
        raise ValueError(f"mwd.transport: one of {tuple(LINKS)}, got {name!r}") from None
