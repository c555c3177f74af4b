"""``can``: the MWD tool's DBC frames (``rigkit/mwd.dbc``) on a CAN bus.

Bit speed every sample, loads every ``loads_every``-th, probe and reply on ids 0x103 /
0x104 of the same bus; microsecond timestamps modulo 2^32 unwrapped near the arrival time.
Its table is ``[can]`` (:class:`~rigkit.transport.can.CanSettings`).
"""

from __future__ import annotations

from typing import Any

from rigkit.transport.can import CanChannel, CanSettings
from rigkit.transport.channel import Channel
from rigkit.transport.links.base import ClockReading, LinkEnds, MwdLink, Uplink, register_link
from rigkit.wire import (
    SEQUENCE_MODULO_CAN,
    BitMeasurement,
    BitReading,
    CanFrame,
    ClockProbe,
    ClockReply,
    DecodedBitSpeed,
    DecodedClock,
    DecodedLoads,
    WireError,
    decode_mwd_frame,
    encode_clock_frame,
    encode_mwd_frames,
    unwrap_timestamp_us,
)


def _frame(item: Any) -> DecodedBitSpeed | DecodedLoads | DecodedClock:
    return decode_mwd_frame(item if isinstance(item, CanFrame) else CanFrame(-1, b""))


@register_link
class CanLink(MwdLink):
    name = "can"
    TABLE = "can"
    Settings = CanSettings
    sequence_modulo = SEQUENCE_MODULO_CAN

    def open(self, ends: LinkEnds, sending: bool) -> Channel[Any]:
        return CanChannel(ends.table("can"))

    def open_downlink(self, ends: LinkEnds, uplink: Channel[Any], tool_side: bool) -> Channel[Any]:
        return uplink  # the same bus

    def encode(self, m: BitMeasurement, with_loads: bool) -> list[Any]:
        return encode_mwd_frames(m, with_loads=with_loads)

    def decode(self, item: Any, arrival_ns: int) -> Uplink:
        decoded = _frame(item)
        if isinstance(decoded, DecodedBitSpeed):
            t_ns = unwrap_timestamp_us(decoded.timestamp_us, arrival_ns)
            return BitReading(t_ns, decoded.seq, decoded.bit_speed, decoded.status)
        if isinstance(decoded, DecodedClock):
            if decoded.controller:
                raise WireError("a clock probe on the uplink")
            return ClockReading(unwrap_timestamp_us(decoded.time_us, arrival_ns), decoded.probe_id)
        return decoded

    def encode_probe(self, probe: ClockProbe) -> Any:
        return encode_clock_frame(probe.t_ns, probe.probe_id, controller=True)

    def decode_probe(self, item: Any, arrival_ns: int) -> ClockProbe:
        decoded = _frame(item)
        if not (isinstance(decoded, DecodedClock) and decoded.controller):
            raise WireError("not a clock probe")
        return ClockProbe(unwrap_timestamp_us(decoded.time_us, arrival_ns), decoded.probe_id)

    def encode_reply(self, reply: ClockReply) -> Any:
        return encode_clock_frame(reply.tool_ns, reply.probe_id, controller=False)
