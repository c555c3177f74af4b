"""``zenoh``: the ``BitMeasurement`` and ``ClockReply`` structs on
:data:`~rigkit.wire.KEY_MWD`, probes on :data:`~rigkit.wire.KEY_MWD_PROBE`, over the
services' own Zenoh session (``[zenoh]``); no table of its own."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from rigkit.transport.channel import Channel
from rigkit.transport.links.base import ClockReading, LinkEnds, MwdLink, Uplink, register_link
from rigkit.transport.zenoh import ZenohSession
from rigkit.wire import (
    KEY_MWD,
    KEY_MWD_PROBE,
    MWD_STATUS_OK,
    SEQUENCE_MODULO_ZENOH,
    BitMeasurement,
    BitReading,
    ClockProbe,
    ClockReply,
    NonFiniteValueError,
)


def _session(ends: LinkEnds) -> ZenohSession:
    if ends.zenoh is None:
        raise ValueError("the zenoh MWD link needs a Zenoh session")
    return ends.zenoh


@register_link
class ZenohLink(MwdLink):
    name = "zenoh"
    sequence_modulo = SEQUENCE_MODULO_ZENOH

    def open(self, ends: LinkEnds, sending: bool) -> Channel[Any]:
        return _session(ends).channel(KEY_MWD, publish=sending, subscribe=not sending)

    def open_downlink(self, ends: LinkEnds, uplink: Channel[Any], tool_side: bool) -> Channel[Any]:
        return _session(ends).channel(KEY_MWD_PROBE, publish=not tool_side, subscribe=tool_side)

    def encode(self, m: BitMeasurement, with_loads: bool) -> list[Any]:
        return [replace(m, seq=m.seq % SEQUENCE_MODULO_ZENOH).encode()]

    def decode(self, item: Any, arrival_ns: int) -> Uplink:
        payload = bytes(item)
        if payload[:4] == ClockReply.MAGIC:
            reply = ClockReply.decode(payload)
            return ClockReading(reply.tool_ns, reply.probe_id)
        try:
            m = BitMeasurement.decode(payload)
        except NonFiniteValueError:
            return BitReading(arrival_ns, -1, math.nan, MWD_STATUS_OK)
        return BitReading(m.t_ns, m.seq, m.bit_speed, MWD_STATUS_OK)

    def encode_probe(self, probe: ClockProbe) -> Any:
        return probe.encode()

    def decode_probe(self, item: Any, arrival_ns: int) -> ClockProbe:
        return ClockProbe.decode(bytes(item))

    def encode_reply(self, reply: ClockReply) -> Any:
        return reply.encode()
