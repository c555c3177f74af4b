"""The MWD links by name (:data:`LINKS`): how bit-speed samples travel from the tool.

A link knows its channel (opened from the services' shared ``[can]`` / ``[zenoh]`` tables)
and its codec: the plant's tool encodes a :class:`~rigkit.wire.BitMeasurement` into the
link's items, the controller decodes each item into a :class:`~rigkit.wire.BitReading`
(or :class:`~rigkit.wire.DecodedLoads`, which the law does not use).  Neither service
names a link: both look up ``[mwd] transport`` here.

A link also carries the clock exchange (:mod:`controller.clock_sync`): the controller's
:class:`~rigkit.wire.ClockProbe` down to the tool, the tool's
:class:`~rigkit.wire.ClockReply` up with the samples (so lockstep counts it as an MWD
item), decoded into a :class:`ClockReading`.

* ``can``: the DBC frames of ``rigkit/mwd.dbc`` (bit speed every sample, loads every
  ``loads_every``-th, probe and reply on ids 0x103 / 0x104 of the same bus), microsecond
  timestamps modulo 2^32 unwrapped near the arrival time;
* ``zenoh``: the ``BitMeasurement`` and ``ClockReply`` structs on
  :data:`~rigkit.wire.KEY_MWD`, probes on :data:`~rigkit.wire.KEY_MWD_PROBE`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from rigkit.settings import Settings, setting
from rigkit.transport.can import CanChannel, CanSettings
from rigkit.transport.channel import Channel
from rigkit.transport.zenoh import ZenohSession
from rigkit.wire import (
    KEY_MWD,
    KEY_MWD_PROBE,
    MWD_STATUS_OK,
    SEQUENCE_MODULO_CAN,
    SEQUENCE_MODULO_ZENOH,
    BitMeasurement,
    BitReading,
    CanFrame,
    ClockProbe,
    ClockReply,
    DecodedBitSpeed,
    DecodedClock,
    DecodedLoads,
    NonFiniteValueError,
    WireError,
    decode_mwd_frame,
    encode_clock_frame,
    encode_mwd_frames,
    unwrap_timestamp_us,
)


@dataclass(frozen=True)
class ClockReading:
    """The tool's clock ``tool_ns`` when probe ``probe_id`` (modulo 256 on CAN) arrived."""

    tool_ns: int
    probe_id: int


Uplink = BitReading | DecodedLoads | ClockReading


@dataclass(frozen=True)
class LinkEnds:
    """What a link may open its channel on: the services' ``[can]`` and Zenoh session."""

    can: CanSettings
    zenoh: ZenohSession | None


@dataclass(frozen=True)
class MwdLinkSettings(Settings):
    """The controller's ``[mwd]`` table: ``transport``, the MWD link by name."""

    SECTION = "mwd"

    transport: str = setting("can", choices=lambda: tuple(LINKS), help="the MWD link by name")


@dataclass(frozen=True)
class MwdLink:
    name: str
    open: Callable[[LinkEnds, bool], Channel[Any]]  # (ends, sending) -> channel
    encode: Callable[[BitMeasurement, bool], list[Any]]  # (sample, with loads) -> items
    decode: Callable[[Any, int], Uplink]  # (item, arrival ns); WireError
    # the downlink for clock probes: (ends, uplink channel, tool side) -> channel
    open_downlink: Callable[[LinkEnds, Channel[Any], bool], Channel[Any]]
    encode_probe: Callable[[ClockProbe], Any]
    decode_probe: Callable[[Any, int], ClockProbe]  # (item, arrival ns); WireError
    encode_reply: Callable[[ClockReply], Any]
    sequence_modulo: int  # the width of the sample counter the link carries


def _open_can(ends: LinkEnds, sending: bool) -> Channel[Any]:
    return CanChannel(ends.can)


def _same_bus(ends: LinkEnds, uplink: Channel[Any], tool_side: bool) -> Channel[Any]:
    return uplink


def _encode_can(m: BitMeasurement, with_loads: bool) -> list[Any]:
    frames = encode_mwd_frames(m)
    return frames if with_loads else frames[:1]


def _decode_can_frame(item: Any) -> DecodedBitSpeed | DecodedLoads | DecodedClock:
    return decode_mwd_frame(item if isinstance(item, CanFrame) else CanFrame(-1, b""))


def _decode_can(item: Any, arrival_ns: int) -> Uplink:
    decoded = _decode_can_frame(item)
    if isinstance(decoded, DecodedBitSpeed):
        t_ns = unwrap_timestamp_us(decoded.timestamp_us, arrival_ns)
        return BitReading(t_ns, decoded.seq, decoded.bit_speed, decoded.status)
    if isinstance(decoded, DecodedClock):
        if decoded.controller:
            raise WireError("a clock probe on the uplink")
        return ClockReading(unwrap_timestamp_us(decoded.time_us, arrival_ns), decoded.probe_id)
    return decoded


def _decode_can_probe(item: Any, arrival_ns: int) -> ClockProbe:
    decoded = _decode_can_frame(item)
    if not (isinstance(decoded, DecodedClock) and decoded.controller):
        raise WireError("not a clock probe")
    return ClockProbe(unwrap_timestamp_us(decoded.time_us, arrival_ns), decoded.probe_id)


def _open_zenoh(ends: LinkEnds, sending: bool) -> Channel[Any]:
    if ends.zenoh is None:
        raise ValueError("the zenoh MWD link needs a Zenoh session")
    return ends.zenoh.channel(KEY_MWD, publish=sending, subscribe=not sending)


def _open_zenoh_probes(ends: LinkEnds, uplink: Channel[Any], tool_side: bool) -> Channel[Any]:
    if ends.zenoh is None:
        raise ValueError("the zenoh MWD link needs a Zenoh session")
    return ends.zenoh.channel(KEY_MWD_PROBE, publish=not tool_side, subscribe=tool_side)


def _encode_zenoh(m: BitMeasurement, with_loads: bool) -> list[Any]:
    return [replace(m, seq=m.seq % SEQUENCE_MODULO_ZENOH).encode()]


def _decode_zenoh(item: Any, arrival_ns: int) -> Uplink:
    payload = bytes(item)
    if payload[:4] == ClockReply.MAGIC:
        reply = ClockReply.decode(payload)
        return ClockReading(reply.tool_ns, reply.probe_id)
    try:
        m = BitMeasurement.decode(payload)
    except NonFiniteValueError:
        return BitReading(arrival_ns, -1, math.nan, MWD_STATUS_OK)
    return BitReading(m.t_ns, m.seq, m.bit_speed, MWD_STATUS_OK)


def _decode_zenoh_probe(item: Any, arrival_ns: int) -> ClockProbe:
    return ClockProbe.decode(bytes(item))


LINKS: dict[str, MwdLink] = {
    "can": MwdLink(
        "can",
        _open_can,
        _encode_can,
        _decode_can,
        _same_bus,
        lambda p: encode_clock_frame(p.t_ns, p.probe_id, controller=True),
        _decode_can_probe,
        lambda r: encode_clock_frame(r.tool_ns, r.probe_id, controller=False),
        SEQUENCE_MODULO_CAN,
    ),
    "zenoh": MwdLink(
        "zenoh",
        _open_zenoh,
        _encode_zenoh,
        _decode_zenoh,
        _open_zenoh_probes,
        ClockProbe.encode,
        _decode_zenoh_probe,
        ClockReply.encode,
        SEQUENCE_MODULO_ZENOH,
    ),
}


def mwd_link(name: str) -> MwdLink:
    try:
        return LINKS[name]
    except KeyError:
        raise ValueError(f"mwd.transport: one of {tuple(LINKS)}, got {name!r}") from None
