"""Transports: in-memory, fault injection, virtual CAN, Zenoh on loopback, endpoint rules."""

from __future__ import annotations

import time
import uuid

import pytest

from rigkit.settings import SettingsError
from rigkit.transport.can import CanChannel, CanSettings
from rigkit.transport.channel import (
    CountingChannel,
    InMemoryChannel,
    TransportConfigError,
    require_loopback_endpoint,
)
from rigkit.transport.faults import FaultInjector, FaultSettings
from rigkit.transport.zenoh import ZenohSession, ZenohSettings
from rigkit.wire import CanFrame


def test_in_memory_channel_is_fifo_and_refuses_sends_when_closed():
    ch: InMemoryChannel[int] = InMemoryChannel()
    for i in range(3):
        ch.send(i)
    assert [ch.recv(), ch.recv(), ch.recv(), ch.recv()] == [0, 1, 2, None]
    ch.close()
    with pytest.raises(ConnectionError):
        ch.send(1)


def test_fault_injector_is_seeded_and_counts_what_it_does():
    def run(seed):
        sink: InMemoryChannel[bytes] = InMemoryChannel()
        counting: CountingChannel[bytes] = CountingChannel(sink)
        faulty = FaultInjector(
            counting, FaultSettings(drop=0.3, duplicate=0.1, reorder=0.1, corrupt=0.1, seed=seed)
        )
        for i in range(2000):
            faulty.send(i.to_bytes(4, "little"))
        out = []
        while (item := sink.recv()) is not None:
            out.append(item)
        return out, faulty.counts, counting.sent

    a, counts, sent = run(1)
    b, _, _ = run(1)
    assert a == b
    assert sent == len(a)
    assert 500 < counts["dropped"] < 700
    assert counts["duplicated"] > 100 and counts["reordered"] > 100 and counts["corrupted"] > 100
    with pytest.raises(SettingsError, match=r"faults\.drop"):
        FaultSettings(drop=1.5)


@pytest.mark.parametrize(
    "endpoint",
    [
        "tcp/0.0.0.0:7447",
        "tcp/10.0.0.1:7447",
        "tcp/localhost",
        "udp/192.168.1.2:1",
        "tcp/127.0.0.1:99999",
    ],
)
def test_only_loopback_endpoints_are_accepted(endpoint):
    with pytest.raises(TransportConfigError):
        require_loopback_endpoint(endpoint)
    assert require_loopback_endpoint("tcp/127.0.0.1:7447")
    assert require_loopback_endpoint("tcp/[::1]:7447")


def test_can_settings_refuse_multicast_and_remote_hosts():
    with pytest.raises(TransportConfigError, match="multicast"):
        CanChannel(CanSettings("udp_multicast", "239.0.0.1"))
    with pytest.raises(TransportConfigError):
        CanChannel(CanSettings("remote", "ws://0.0.0.0:54701/"))


def test_virtual_can_round_trip():
    name = f"test-{uuid.uuid4().hex[:8]}"
    with (
        CanChannel(CanSettings("virtual", name)) as a,
        CanChannel(CanSettings("virtual", name)) as b,
    ):
        a.send(CanFrame(0x101, bytes(range(8))))
        frame = b.recv(1.0)
    assert frame == CanFrame(0x101, bytes(range(8)))


def test_can_channel_without_a_server_does_not_raise():
    ch = CanChannel(CanSettings("remote", "ws://127.0.0.1:9/", reconnect_interval_s=0.01))
    assert not ch.connected
    ch.send(CanFrame(0x101, bytes(8)))
    assert ch.recv(0.0) is None
    assert ch.send_failures == 1


@pytest.mark.network
def test_zenoh_pair_on_loopback():
    from hil.harness.session import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    a = ZenohSession(ZenohSettings(listen=[endpoint], connect=[]))
    b = ZenohSession(ZenohSettings(connect=[endpoint]))
    try:
        pub = a.channel("stickslip/test", subscribe=False)
        sub = b.channel("stickslip/test", publish=False)
        deadline = time.monotonic() + 10.0
        got = None
        while got is None and time.monotonic() < deadline:
            pub.send(b"hello")
            got = sub.recv(0.1)
        assert got == b"hello"
    finally:
        a.close()
        b.close()
