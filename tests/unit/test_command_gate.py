"""The top-drive gateway: one writer at a time, and the deadman ramp, against rules worked
out by hand (times in ns of the plant's clock)."""

from __future__ import annotations

import pytest

from plant_emulator.command_gate import CommandGate, GatewaySettings
from plant_emulator.config import PlantConfig
from plant_emulator.emulator import PlantEmulator
from rigkit.settings import SettingsError, from_mapping
from rigkit.telemetry import TraceSink
from rigkit.transport.channel import InMemoryChannel
from rigkit.well import default_well
from rigkit.wire import LEASE_DEADMAN, LEASE_FREE, LEASE_HELD, TopDriveCommand, TopDriveLease

MS = 1_000_000
A, B = (1, 100), (2, 200)  # (writer, epoch)


def _cmd(who, seq, omega=20.0):
    return TopDriveCommand(0, seq, omega, 0, *who)


def _gate(**kw):
    return CommandGate(GatewaySettings(**kw), safe_speed=10.0, lo=0.0, hi=150.0)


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
    assert gate.refused == {"not_allowed": 1, "lease_held": 0, "replayed": 0, "out_of_range": 2}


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
    )
    for k in range(1, 101):  # 10 ms periods up to 1 s
        commands.send(TopDriveCommand(0, k, 30.0, 0, *A).encode())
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
    gate = CommandGate(GatewaySettings(), safe_speed=10.0, lo=0.0, hi=150.0, period_s=0.01)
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
