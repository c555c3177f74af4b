"""One contract, re-run over every registered MWD link (python-can's back-to-back test):
order and timestamps, loss, malformed items, the clock exchange and a reconnect, each
through the link's real channels on loopback.

A link registered in :data:`rigkit.transport.links.LINKS` without a :data:`PAIRS` entry
here fails :func:`test_every_registered_link_is_under_the_contract`: the contract is the
entry fee of a new link.
"""

from __future__ import annotations

import contextlib
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pytest
from can_remote.server import RemoteServer

from hil.harness.session import free_port
from rigkit.transport.can import CanSettings
from rigkit.transport.channel import Channel, InMemoryChannel
from rigkit.transport.faults import FaultInjector, FaultSettings
from rigkit.transport.links import LINKS, ClockReading, LinkEnds, MwdLink, mwd_link
from rigkit.transport.zenoh import ZenohSession, ZenohSettings
from rigkit.wire import BitMeasurement, BitReading, ClockProbe, ClockReply, WireError

pytestmark = pytest.mark.network

T0_NS = 1_000_000_000


@dataclass
class Pair:
    """Both ends of a link: the tool's (``tool``, sending) and the controller's."""

    link: MwdLink
    tool: Channel[Any]
    controller: Channel[Any]
    tool_probes: Channel[Any]
    controller_probes: Channel[Any]
    junk: Any  # an item no decoder can read


def _receive(channel: Channel[Any], count: int, timeout_s: float = 5.0) -> list[Any]:
    out: list[Any] = []
    deadline = time.monotonic() + timeout_s
    while len(out) < count and time.monotonic() < deadline:
        item = channel.recv(0.05)
        if item is not None:
            out.append(item)
    return out


def _settle(pair: Pair) -> None:
    """A link over a network needs its subscription up before the first sample counts."""
    deadline = time.monotonic() + 10.0
    probe = BitMeasurement(T0_NS, 0, 1.0, 0.0, 0.0)
    while time.monotonic() < deadline:
        for item in pair.link.encode(probe, False):
            pair.tool.send(item)
        if pair.controller.recv(0.1) is not None:
            break
    while pair.controller.recv(0.2) is not None:  # what else was in flight
        pass


@contextlib.contextmanager
def _can_pair() -> Iterator[Pair]:
    settings = CanSettings("virtual", f"contract-{uuid.uuid4().hex[:8]}")
    ends = LinkEnds({"can": settings}, None)
    link = mwd_link("can")
    tool = link.open(ends, True)
    controller = link.open(ends, False)
    try:
        yield Pair(
            link,
            tool,
            controller,
            link.open_downlink(ends, tool, True),
            link.open_downlink(ends, controller, False),
            junk=type(link.encode(BitMeasurement(0, 0, 0.0, 0.0, 0.0), False)[0])(0x101, b"\x01"),
        )
    finally:
        tool.close()
        controller.close()


@contextlib.contextmanager
def _zenoh_pair() -> Iterator[Pair]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    plant = ZenohSession(ZenohSettings(listen=[endpoint], connect=[]))
    ctl = ZenohSession(ZenohSettings(connect=[endpoint]))
    link = mwd_link("zenoh")
    tool_ends, ctl_ends = LinkEnds({}, plant), LinkEnds({}, ctl)
    tool = link.open(tool_ends, True)
    controller = link.open(ctl_ends, False)
    try:
        pair = Pair(
            link,
            tool,
            controller,
            link.open_downlink(tool_ends, tool, True),
            link.open_downlink(ctl_ends, controller, False),
            junk=b"\x00garbage, not a struct",
        )
        _settle(pair)
        yield pair
    finally:
        ctl.close()
        plant.close()


PAIRS: dict[str, Callable[[], contextlib.AbstractContextManager[Pair]]] = {
    "can": _can_pair,
    "zenoh": _zenoh_pair,
}


def test_every_registered_link_is_under_the_contract():
    assert set(PAIRS) == set(LINKS)


@pytest.fixture(params=sorted(LINKS))
def link_pair(request: pytest.FixtureRequest) -> Iterator[Pair]:
    with PAIRS[request.param]() as p:
        yield p


def _samples(n: int, start_seq: int = 1) -> list[BitMeasurement]:
    return [
        BitMeasurement(T0_NS + k * 5_000_000, start_seq + k, 5.0 + 0.01 * k, 1e4, 9.7e4)
        for k in range(n)
    ]


def _readings(pair: Pair, sent: list[BitMeasurement]) -> list[BitReading]:
    items = _receive(pair.controller, len(sent))
    arrival = sent[-1].t_ns + 50_000_000
    out = [pair.link.decode(item, arrival) for item in items]
    return [r for r in out if isinstance(r, BitReading)]


def test_samples_arrive_in_order_with_their_instants_and_values(link_pair):
    pair = link_pair
    sent = _samples(40)
    for m in sent:
        for item in pair.link.encode(m, False):
            pair.tool.send(item)
    got = _readings(pair, sent)
    modulo = pair.link.sequence_modulo
    assert [r.seq for r in got] == [m.seq % modulo for m in sent]
    for reading, m in zip(got, sent, strict=True):
        assert abs(reading.t_ns - m.t_ns) < 1_000  # CAN carries microseconds
        assert reading.bit_speed == pytest.approx(m.bit_speed, abs=0.005)


def test_the_counter_wraps_at_the_link_s_width(link_pair):
    pair = link_pair
    modulo = pair.link.sequence_modulo
    sent = _samples(4, start_seq=modulo - 2)
    for m in sent:
        for item in pair.link.encode(m, False):
            pair.tool.send(item)
    assert [r.seq for r in _readings(pair, sent)] == [modulo - 2, modulo - 1, 0, 1]


def test_lost_items_leave_gaps_the_sequence_shows_and_the_rest_in_order(link_pair):
    pair = link_pair
    lossy = FaultInjector(pair.tool, FaultSettings(drop=0.3, seed=7))
    sent = _samples(100)
    for m in sent:
        for item in pair.link.encode(m, False):
            lossy.send(item)
    expected = 100 - lossy.counts["dropped"]
    items = _receive(pair.controller, expected)
    seqs = [pair.link.decode(item, sent[-1].t_ns).seq for item in items]
    assert len(seqs) == expected and 50 < expected < 90
    assert seqs == sorted(seqs)
    assert len(set(seqs)) == len(seqs)


def test_a_malformed_item_is_a_wire_error_and_the_stream_goes_on(link_pair):
    pair = link_pair
    pair.tool.send(pair.junk)
    sent = _samples(3)
    for m in sent:
        for item in pair.link.encode(m, False):
            pair.tool.send(item)
    items = _receive(pair.controller, 4)
    assert len(items) == 4
    with pytest.raises(WireError):
        pair.link.decode(items[0], T0_NS)
    assert [pair.link.decode(i, T0_NS).seq for i in items[1:]] == [1, 2, 3]


def test_the_clock_exchange_goes_down_and_comes_back(link_pair):
    pair = link_pair
    probe = ClockProbe(T0_NS + 123_000, 7)
    pair.controller_probes.send(pair.link.encode_probe(probe))
    (down,) = _receive(pair.tool_probes, 1)
    heard = pair.link.decode_probe(down, probe.t_ns + 1_000_000)
    assert heard.probe_id == 7 and abs(heard.t_ns - probe.t_ns) < 1_000
    pair.tool.send(pair.link.encode_reply(ClockReply(T0_NS + 5_000_000, heard.probe_id)))
    replies = [
        r
        for r in (pair.link.decode(i, T0_NS + 6_000_000) for i in _receive(pair.controller, 1))
        if isinstance(r, ClockReading)
    ]
    assert replies and replies[0].probe_id == 7
    assert abs(replies[0].tool_ns - (T0_NS + 5_000_000)) < 1_000


def test_a_bit_speed_sample_never_reads_as_a_probe(link_pair):
    pair = link_pair
    (item, *_) = pair.link.encode(_samples(1)[0], True)
    with pytest.raises((WireError, ValueError)):
        pair.link.decode_probe(item, T0_NS)


def test_the_can_link_takes_up_again_when_its_bus_server_comes_back():
    port = free_port()
    settings = CanSettings("remote", f"ws://127.0.0.1:{port}/", reconnect_interval_s=0.05)
    link = mwd_link("can")
    ends = LinkEnds({"can": settings}, None)

    def serve() -> RemoteServer:
        server = RemoteServer(host="127.0.0.1", port=port, channel="contract", interface="virtual")
        threading.Thread(target=server.serve_forever, daemon=True).start()
        return server

    server = serve()
    tool, controller = link.open(ends, True), link.open(ends, False)
    try:
        sample = _samples(1)[0]
        deadline = time.monotonic() + 10.0
        while controller.recv(0.05) is None and time.monotonic() < deadline:
            tool.send(link.encode(sample, False)[0])
        server.shutdown()
        server.server_close()
        server = serve()
        got = None
        deadline = time.monotonic() + 15.0
        while got is None and time.monotonic() < deadline:
            tool.send(link.encode(sample, False)[0])
            got = controller.recv(0.1)
        assert got is not None, "no frame after the server came back"
        assert link.decode(got, sample.t_ns).seq == sample.seq
    finally:
        tool.close()
        controller.close()
        server.shutdown()
        server.server_close()


def test_the_in_memory_channel_keeps_the_contract_of_order():
    channel: InMemoryChannel[int] = InMemoryChannel()
    for k in range(5):
        channel.send(k)
    assert _receive(channel, 5, 0.1) == [0, 1, 2, 3, 4]
