"""The top-drive gateway: one authenticated writer at a time, and the deadman ramp, against
rules worked out by hand (times in ns of the plant's clock)."""

from __future__ import annotations

import dataclasses

import pytest

from plant_emulator.command_gate import CommandGate, GatewaySettings
from plant_emulator.config import PlantConfig
from plant_emulator.emulator import PlantEmulator
from rigkit.command_auth import WriterKeys, signed, signed_payload
from rigkit.settings import SettingsError, from_mapping
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.well import default_well
from rigkit.wire import LEASE_DEADMAN, LEASE_FREE, LEASE_HELD, TopDriveCommand, TopDriveLease

MS = 1_000_000
A, B = (1, 100), (2, 200)  # (writer, epoch)
KEYS = {1: bytes(range(32)), 2: bytes(range(32, 64))}  # each writer's own key


def _cmd(who, seq, omega=20.0):
    return signed(TopDriveCommand(0, seq, omega, 0, *who), KEYS[who[0]])


def _gate(keys=None, **kw):
    keys = keys or WriterKeys(KEYS)
    return CommandGate(GatewaySettings(**kw), keys, safe_speed=10.0, lo=0.0, hi=150.0)


def test_the_first_writer_takes_the_lease_and_a_second_is_refused_while_it_lasts():
    gate = _gate(lease_s=1.0)
    ok, events = gate.admit(_cmd(A, 0), 0)
    assert ok and events == ["writer 1 epoch 100 holds the top drive"]
    for k in range(1, 5):
        ok, events = gate.admit(_cmd(B, k), k * 200 * MS)
        assert not ok
        # one event for the intruder, however many commands it sends
        assert events == (
            ["command refused (lease_held) from writer 2 epoch 200; held by 1 epoch 100"]
            if k == 1
            else []
        )
        assert gate.admit(_cmd(A, k), k * 200 * MS)[0]
    assert gate.refused["lease_held"] == 4
    assert gate.status(800 * MS) == TopDriveLease(800 * MS, 1, 100, LEASE_HELD, 4)


def test_a_silent_holder_loses_the_lease_to_the_next_writer_after_lease_s():
    gate = _gate(lease_s=1.0, deadman_s=2.0)
    gate.admit(_cmd(A, 0), 0)
    assert not gate.admit(_cmd(B, 0), 1000 * MS)[0]  # exactly lease_s: still held
    ok, events = gate.admit(_cmd(B, 1), 1001 * MS)
    assert ok
    assert events == [
        "writer 2 epoch 200 holds the top drive, taken from 1 epoch 100 (silent 1.00 s)"
    ]
    assert gate.takeovers == 1
    # the restarted first writer (a new epoch) now waits in turn
    assert not gate.admit(_cmd((1, 101), 0), 1002 * MS)[0]


def test_the_holders_sequence_must_grow():
    gate = _gate()
    assert gate.admit(_cmd(A, 5), 0)[0]
    assert not gate.admit(_cmd(A, 5), 1)[0]  # a duplicate
    assert not gate.admit(_cmd(A, 3), 2)[0]  # reordered, or replayed
    assert gate.admit(_cmd(A, 6), 3)[0]
    assert gate.refused["replayed"] == 2


def test_writers_outside_the_allowed_list_and_speeds_outside_the_drive_are_refused():
    gate = _gate(allowed_writers=[1])
    assert not gate.admit(_cmd(B, 0), 0)[0]
    assert gate.holder is None  # a refused writer takes nothing
    assert not gate.admit(_cmd(A, 0, omega=151.0), 0)[0]
    assert not gate.admit(_cmd(A, 1, omega=-0.1), 0)[0]
    assert gate.admit(_cmd(A, 2, omega=150.0), 0)[0]
    assert gate.refused == {
        "not_allowed": 1,
        "unknown_writer": 0,
        "bad_signature": 0,
        "out_of_range": 2,
        "replayed": 0,
        "seq_jump": 0,
        "lease_held": 0,
    }


def test_a_writer_id_and_epoch_copied_off_the_wire_are_worth_nothing_without_the_key():
    """The impersonation of the security review: a peer reads the holder's (writer, epoch)
    off the lease key and sends a higher seq.  Unsigned, signed with another key, or a
    genuine command altered after signing: each refused as bad_signature, once reported."""
    gate = _gate()
    assert gate.admit(_cmd(A, 0), 0)[0]
    forged = TopDriveCommand(0, 1, 40.0, 0, *A)  # unsigned: the tag is zeros
    ok, events = gate.admit(forged, MS)
    assert not ok
    assert events == [
        "command refused (bad_signature) from writer 1 epoch 100; held by 1 epoch 100"
    ]
    assert not gate.admit(signed(TopDriveCommand(0, 2, 40.0, 0, *A), KEYS[2]), 2 * MS)[0]
    altered = dataclasses.replace(_cmd(A, 3, omega=20.0), omega=40.0)
    assert not gate.admit(altered, 3 * MS)[0]
    assert gate.refused["bad_signature"] == 3 and gate.last_seq == 0
    # the genuine writer carries on, its counter untouched by what was refused
    assert gate.admit(_cmd(A, 1), 4 * MS)[0]


def test_the_tag_is_checked_against_the_bytes_received():
    payload = signed_payload(TopDriveCommand(0, 0, 20.0, 0, *A), KEYS[1])
    cmd, body = TopDriveCommand.decode(payload), payload[:-16]
    assert not _gate().admit(cmd, 0, body[:-1] + bytes([body[-1] ^ 1]))[0]
    assert _gate().admit(cmd, 0, body)[0]


def test_a_writer_with_no_key_is_refused_and_a_shared_bench_key_admits_any_writer():
    gate = _gate(WriterKeys({1: KEYS[1]}))
    cmd = signed(TopDriveCommand(0, 0, 20.0, 0, *B), KEYS[1])  # right key, unknown writer
    assert not gate.admit(cmd, 0)[0] and gate.refused["unknown_writer"] == 1
    shared = _gate(WriterKeys(shared=KEYS[1]))
    assert shared.admit(cmd, 0)[0]
    assert not shared.admit(_cmd(B, 1), MS)[0]  # writer 2's own key is not the bench's
    assert shared.refused["bad_signature"] == 1


def test_no_single_frame_can_poison_the_holders_counter():
    """The 2^64 - 1 frame: more than seq_window ahead, refused, and the genuine sequence
    goes on; within the window it is admitted."""
    gate = _gate(seq_window=1000)
    assert gate.admit(_cmd(A, 10), 0)[0]
    ok, events = gate.admit(_cmd(A, 2**64 - 1), MS)
    assert not ok and events[0].startswith("command refused (seq_jump) from writer 1")
    assert not gate.admit(_cmd(A, 1011), 2 * MS)[0]
    assert gate.admit(_cmd(A, 1010), 3 * MS)[0]  # exactly the window
    assert gate.admit(_cmd(A, 1011), 4 * MS)[0]
    assert gate.refused["seq_jump"] == 2 and gate.refused["replayed"] == 0


def test_a_recording_of_an_earlier_run_cannot_take_the_drive_back():
    """Signed commands of writer 1's first run, replayed after its second run went silent:
    an epoch older than one the writer has held is refused as replayed."""
    gate = _gate(lease_s=1.0)
    assert gate.admit(_cmd(A, 5), 0)[0]
    restarted = (1, 150)
    assert gate.admit(_cmd(restarted, 0), 1100 * MS)[0]
    assert not gate.admit(_cmd(A, 6), 3000 * MS)[0]  # the lease is free, the epoch old
    assert gate.refused["replayed"] == 1 and gate.holder == restarted
    assert gate.admit(_cmd((1, 151), 0), 3001 * MS)[0]  # a newer run still may


def test_the_runtimes_payload_is_the_signed_command():
    cmd = TopDriveCommand(7, 8, 9.5, 0, 1, 100, 3)
    payload = signed_payload(cmd, KEYS[1])
    assert payload == signed(cmd, KEYS[1]).encode()
    assert TopDriveCommand.decode(payload) == signed(cmd, KEYS[1])
    assert payload[:-16] == cmd.encode()[:-16] and payload[-16:] != bytes(16)


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"x": "/k"}, r"gateway\.writer_keys: a writer id from 1 to 4294967295, got 'x'"),
        ({"0": "/k"}, r"gateway\.writer_keys: a writer id"),
        ({"1": ""}, r"gateway\.writer_keys\.1: a key file, got an empty path"),
        ({"1": 5}, r"gateway\.writer_keys\.1: expected a string, got 5"),
    ],
)
def test_bad_writer_keys_name_the_key(keys, message):
    with pytest.raises(SettingsError, match=message):
        from_mapping(PlantConfig, {"gateway": {"writer_keys": keys}})


def test_the_deadman_starts_after_deadman_s_of_silence_and_ramps_to_the_safe_speed():
    gate = _gate(lease_s=0.5, deadman_s=0.5, safe_ramp_rad_s2=2.0)
    assert gate.deadman(10_000 * MS) == []  # never armed before a first command
    gate.admit(_cmd(A, 0), 0)
    assert gate.deadman(500 * MS) == [] and not gate.deadman_active
    assert gate.deadman(501 * MS) == ["deadman: no command for 0.50 s, ramping to 10 rad/s"]
    assert gate.status(600 * MS).state == LEASE_DEADMAN
    # 2 rad/s^2 for 0.25 s from 30 rad/s, then it stops at the safe speed
    assert gate.ramp(30.0, 0.25) == pytest.approx(29.5)
    assert gate.ramp(10.2, 0.25) == pytest.approx(10.0)
    assert gate.ramp(4.0, 1.0) == pytest.approx(6.0)
    ok, events = gate.admit(_cmd(A, 1), 700 * MS)
    assert ok and events == ["deadman released by writer 1"] and not gate.deadman_active
    assert gate.status(2000 * MS).state == LEASE_FREE  # silent past lease_s


@pytest.mark.parametrize(
    "key, value",
    [("lease_s", 0.0), ("deadman_s", -1.0), ("safe_ramp_rad_s2", 0.0), ("safe_speed", 1e300)],
)
def test_bad_gateway_settings_name_the_key(key, value):
    with pytest.raises(SettingsError, match=f"gateway.{key}"):
        GatewaySettings(**{key: value})


@pytest.mark.parametrize(
    ("tables", "message"),
    [
        ({"gateway": {"lease_s": 1e-300, "deadman_s": 1e-300}}, r"gateway\.lease_s: must lie in"),
        ({"gateway": {"lease_s": 0.2, "deadman_s": 0.01}}, r"gateway\.deadman_s: must lie in"),
        (
            {"gateway": {"lease_s": 1.0, "deadman_s": 0.5}},
            r"gateway\.deadman_s: must be at least gateway\.lease_s \(1 s\), got 0\.5",
        ),
        (
            {"gateway": {"lease_s": 0.1, "deadman_s": 0.2}, "loop": {"control_rate_hz": 20.0}},
            r"gateway\.lease_s: must be at least 3 control periods \(0\.15 s",
        ),
    ],
)
def test_a_gateway_that_would_switch_the_lease_off_is_refused(tables, message):
    """A lease shorter than three control periods hands the drive to any writer between
    two commands; a deadman shorter than the lease stops a drive whose writer holds it."""
    with pytest.raises(SettingsError, match=message):
        from_mapping(PlantConfig, tables)
    edge = {"gateway": {"lease_s": 0.15, "deadman_s": 0.15}, "loop": {"control_rate_hz": 20.0}}
    assert from_mapping(PlantConfig, edge).gateway.deadman_s == 0.15


def test_the_emulator_ramps_the_drive_to_its_safe_speed_when_commands_stop():
    """Commands at 30 rad/s for 1 s, then none: the drive's target holds 30 for deadman_s,
    then falls at safe_ramp_rad_s2 to omega0 (10 rad/s), as worked out by hand."""
    config = from_mapping(
        PlantConfig,
        {
            "scenario": {"omega0": 10.0},
            "gateway": {"lease_s": 0.5, "deadman_s": 0.5, "safe_ramp_rad_s2": 4.0},
            "mwd": {"transport": "zenoh"},
        },
    )
    commands: InMemoryChannel[bytes] = InMemoryChannel()
    lease: InMemoryChannel[bytes] = InMemoryChannel()
    plant = PlantEmulator(
        config,
        default_well(),
        InMemoryChannel(),
        InMemoryChannel(),
        commands,
        TraceSink("", "gate"),
        lease=lease,
        keys=WriterKeys(KEYS),
    )
    for k in range(1, 101):  # 10 ms periods up to 1 s
        commands.send(signed_payload(TopDriveCommand(0, k, 30.0, 0, *A), KEYS[1]))
        plant.poll_commands()
        plant.advance_to(k * 10 * MS)
    assert plant.top_drive.target == 30.0
    plant.advance_to(1480 * MS)  # the last command came at 0.99 s
    assert plant.top_drive.target == 30.0 and not plant.gate.deadman_active
    plant.advance_to(2000 * MS)
    assert plant.gate.deadman_active  # since 1.49 s
    assert plant.top_drive.target == pytest.approx(30.0 - 4.0 * 0.51, abs=0.005)
    plant.advance_to(8000 * MS)
    assert plant.top_drive.target == pytest.approx(10.0)
    plant.publish_lease()
    statuses = []
    while (payload := lease.recv(0.0)) is not None:
        statuses.append(TopDriveLease.decode(payload))
    assert statuses[-1].state == LEASE_DEADMAN and statuses[-1].writer == 1


def test_the_gate_hands_on_what_it_admits_rate_limited_from_the_drives_target():
    """At most max_command_rate_rad_s2 (80) times the time since the writer's last
    command, one period (10 ms) at least and for a writer's first: a sound controller at
    60 rad/s^2 is never limited, a new writer's step is."""
    gate = CommandGate(
        GatewaySettings(), WriterKeys(KEYS), safe_speed=10.0, lo=0.0, hi=150.0, period_s=0.01
    )
    target, t = 10.0, 0
    for k in range(20):  # the controller's own ramp: 0.6 rad/s per 10 ms period
        cmd = _cmd(A, k, omega=target + 0.6)
        assert gate.admit(cmd, t)[0]
        assert gate.limited(cmd, target, t) == (pytest.approx(target + 0.6), [])
        target, t = target + 0.6, t + 10 * MS
    assert gate.rate_limited == 0
    t += 1100 * MS  # silent past the lease: B takes over and asks for a step
    step = _cmd(B, 0, omega=60.0)
    assert gate.admit(step, t)[0]
    omega, events = gate.limited(step, target, t)
    assert omega == pytest.approx(target + 0.8)  # 80 rad/s^2 for one period
    assert events == [
        f"command rate limited: writer 2 epoch 200 asked 60 rad/s from {target:g}; "
        "at most 80 rad/s^2"
    ]
    # 20 ms later, two commands at once: each may move one period's worth from where
    # the drive is, reported once
    again = _cmd(B, 1, omega=60.0)
    assert gate.admit(again, t + 20 * MS)[0]
    assert gate.limited(again, omega, t + 20 * MS) == (pytest.approx(omega + 1.6), [])
    burst = _cmd(B, 2, omega=60.0)
    assert gate.admit(burst, t + 20 * MS)[0]
    assert gate.limited(burst, omega + 1.6, t + 20 * MS)[0] == pytest.approx(omega + 2.4)
    assert gate.rate_limited == 3 and gate.stats()["rate_limited"] == 3
