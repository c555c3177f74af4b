"""The drawworks (plant_emulator.drawworks), its WOB commands at the gateway and on the
wire, and the controller's WOB policy (controller.wob), against rules worked by hand."""

from __future__ import annotations

import math

import pytest

from controller.floor import at_weight_on_bit, max_wob_for_request, told_friction
from controller.wob import WobAssist, WobSettings
from plant_emulator.command_gate import CommandGate, GatewaySettings
from plant_emulator.drawworks import Drawworks, DrawworksSettings
from rigkit.command_auth import WriterKeys, signed
from rigkit.settings import SettingsError, from_mapping
from rigkit.well import default_well
from rigkit.wire import (
    CAN_ID_WOB_COMMAND,
    CanFrame,
    DrawworksStatus,
    TopDriveCommand,
    WireError,
    WobCommand,
    decode_mwd_frame,
    decode_wob_frame,
    encode_wob_frame,
)

WELL = default_well()
W0 = WELL.weight_on_bit_n
ZETA = WELL.constants().impedance
MS = 1_000_000
KEY = bytes(range(32))
HOLDER = (1, 100)


def test_the_wob_follows_its_setpoint_first_order_within_the_rate_limit():
    dw = Drawworks(DrawworksSettings(enabled=True, time_constant_s=2.0, rate_limit_n_s=5e3), WELL)
    dw.command(W0 - 4e3, W0)  # 4 kN off: (W_c - W) / T = 2 kN/s, within the limit
    dw.advance(0.01)
    assert dw.wob == pytest.approx(W0 - 20.0)
    dw.command(0.5 * W0, W0)  # 48.7 kN off: 24 kN/s asked, 5 kN/s given
    before = dw.wob
    dw.advance(0.1)
    assert dw.wob == pytest.approx(before - 500.0)
    for _ in range(100_000):
        dw.advance(0.01)
    assert dw.wob == pytest.approx(0.5 * W0)


def test_the_wob_stays_within_the_drawworks_range_and_a_long_step_does_not_overshoot():
    s = DrawworksSettings(enabled=True, min_wob_n=20e3, max_wob_n=120e3, rate_limit_n_s=1e6)
    dw = Drawworks(s, WELL)
    dw.jump(500e3)
    assert dw.wob == 120e3
    dw.command(50e3, W0)
    dw.advance(100.0)  # far beyond the time constant: lands on the setpoint
    assert dw.wob == pytest.approx(50e3)


def test_the_rop_follows_the_wob_above_the_threshold():
    dw = Drawworks(DrawworksSettings(enabled=True, rop_threshold_fraction=0.2), WELL)
    assert dw.rop == pytest.approx(WELL.rate_of_penetration_m_s)
    dw.jump(0.6 * W0)
    assert dw.rop == pytest.approx(WELL.rate_of_penetration_m_s * 0.4 / 0.8)
    dw.jump(0.1 * W0)
    assert dw.rop == 0.0


def test_release_goes_back_to_the_drillers_setpoint():
    dw = Drawworks(DrawworksSettings(enabled=True), WELL)
    dw.command(0.5 * W0, 0.9 * W0)
    assert dw.release() is True and dw.target == 0.9 * W0
    assert dw.release() is False  # nothing held any more


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ({"rate_limit_n_s": 0.0}, "drawworks.rate_limit_n_s"),
        ({"time_constant_s": -1.0}, "drawworks.time_constant_s"),
        ({"min_wob_n": 2e5, "max_wob_n": 1e5}, "drawworks.max_wob_n"),
    ],
)
def test_a_drawworks_table_out_of_range_is_refused_naming_the_key(table, key):
    with pytest.raises(SettingsError, match=key.replace(".", r"\.")):
        from_mapping(DrawworksSettings, table, "drawworks")


def test_the_wells_wob_must_lie_within_the_drawworks_range():
    with pytest.raises(SettingsError, match=r"drawworks\.max_wob_n"):
        DrawworksSettings(enabled=True, max_wob_n=50e3).check_well(WELL)
    DrawworksSettings(enabled=False, max_wob_n=50e3).check_well(WELL)  # no drawworks: no rule


def _gate():
    gate = CommandGate(GatewaySettings(), WriterKeys({1: KEY, 2: bytes(32)}), 10.0, 0.0, 150.0)
    held, _ = gate.admit(signed(TopDriveCommand(0, 1, 10.0, 0, *HOLDER), KEY), 0)
    assert held
    return gate


def _wob(seq, wob=60e3, who=HOLDER, key=KEY, driller=W0):
    return signed(WobCommand(0, seq, wob, driller, *who), key)


def _range(w):
    return 5e3 <= w <= 300e3


def test_the_lease_holder_commands_the_wob_in_order():
    gate = _gate()
    assert gate.admit_wob(_wob(1), MS, None, _range)[0]
    assert gate.admit_wob(_wob(2), 2 * MS, None, _range)[0]
    admitted, events = gate.admit_wob(_wob(2), 3 * MS, None, _range)
    assert not admitted and "replayed" in events[0]
    assert gate.wob_refused["replayed"] == 1


@pytest.mark.parametrize(
    ("command", "reason"),
    [
        (lambda: _wob(1, who=(2, 200), key=bytes(32)), "lease_held"),  # not the drive's holder
        (lambda: _wob(1, key=bytes(range(1, 33))), "bad_signature"),
        (lambda: WobCommand(0, 1, 60e3, W0, *HOLDER), "bad_signature"),  # unsigned
        (lambda: _wob(1, who=(9, 1)), "unknown_writer"),
        (lambda: _wob(1, wob=400e3), "out_of_range"),
        (lambda: _wob(1, driller=1e3), "out_of_range"),
    ],
)
def test_a_wob_command_from_outside_the_lease_or_the_range_is_refused(command, reason):
    gate = _gate()
    admitted, events = gate.admit_wob(command(), MS, None, _range)
    assert not admitted and gate.wob_refused[reason] == 1
    assert reason in events[0]
    assert gate.holder == HOLDER  # a WOB command never takes the drive


def test_a_wob_command_cannot_take_an_expired_lease():
    gate = _gate()
    late = int(GatewaySettings().lease_s * 1e9) + MS
    assert not gate.admit_wob(_wob(1), late, None, _range)[0]
    assert gate.wob_writer_silent(late)


def test_the_wob_command_and_the_drawworks_status_round_trip_on_the_wire():
    command = _wob(7, wob=61_234.5)
    assert WobCommand.decode(command.encode()) == command
    status = DrawworksStatus(5, 60_000.0, 61_000.0, 3)
    assert DrawworksStatus.decode(status.encode()) == status
    for bad in (math.nan, -1.0):
        with pytest.raises(WireError):
            WobCommand.decode(WobCommand(0, 1, bad, W0).encode())
    with pytest.raises(WireError):
        WobCommand.decode(status.encode())  # another message's bytes


def test_the_wob_command_frame_of_the_dbc():
    frame = encode_wob_frame(_wob(300, wob=61_234.4))
    assert frame.arbitration_id == CAN_ID_WOB_COMMAND and len(frame.data) == 8
    assert decode_wob_frame(frame) == (61_234.0, W0 // 1, 300 % 256)
    with pytest.raises(WireError):
        decode_wob_frame(CanFrame(CAN_ID_WOB_COMMAND, frame.data[:7]))
    with pytest.raises(WireError):  # the MWD link reads it as the bus's other traffic
        decode_mwd_frame(frame)


def _assist(**kw):
    return WobAssist(WobSettings(**kw), W0)


def test_command_holds_the_wob_below_the_highest_for_the_request():
    assist = _assist(mode="command", rate_n_s=1e6)
    friction = told_friction(WELL)
    assist.observe(W0, 0)
    assist.update(MS, 1.0, friction, ZETA, 2.5, settled=True)
    bound = max_wob_for_request(friction, ZETA, 2.5)
    assert bound == pytest.approx(0.70 * W0, rel=0.01)  # the static bound at 2.5 rad/s
    assert assist.command == pytest.approx((1.0 - WobSettings().margin) * bound)
    assist.update(2 * MS, 1.0, friction, ZETA, 2.5, settled=False)
    assert assist.command == pytest.approx(0.8 * bound)  # coming in: the deeper margin
    assist.update(3 * MS, 1.0, friction, ZETA, 0.5, settled=True)
    assert assist.command == pytest.approx(0.3 * W0)  # never below min_fraction of W_d


def test_the_wob_command_moves_at_its_rate():
    assist = _assist(mode="command", rate_n_s=5e3)
    assist.observe(W0, 0)
    assist.update(MS, 0.1, told_friction(WELL), ZETA, 2.5)
    assert assist.command == pytest.approx(W0 - 500.0)


def test_the_lowest_request_is_the_floor_at_the_wob_held_with_the_margin_in_force():
    assist = _assist(mode="command", rate_n_s=1e6)
    friction = at_weight_on_bit(told_friction(WELL), 0.6 * W0)
    assist.observe(0.6 * W0, 0)
    assist.update(MS, 1.0, friction, ZETA, 2.5, settled=True)  # the WOB held where it goes
    assist.observe(assist.command, 2 * MS)
    held = assist.command / W0
    margin = WobSettings().margin
    # z_floor(W / (1 - margin)): ln(d T_w / zeta) / d at W = held / (1 - margin) of W0
    d = WELL.stribeck_decay / WELL.stribeck_velocity_rad_s
    t_w = held / (1.0 - margin) * told_friction(WELL).weakening_n_m
    expected = math.log(d * t_w / (ZETA + WELL.bit_viscous_damping_n_m_s)) / d
    assert assist.lowest_request(friction, ZETA) == pytest.approx(expected)
    assert expected == pytest.approx(2.5, abs=1e-9)  # the floor of the WOB held: the request
    assert _assist(mode="advise").lowest_request(friction, ZETA) == 0.0


def test_advise_passes_the_drillers_wob_on():
    assist = _assist(mode="advise")
    assert assist.set_driller(1.2 * W0)[0].startswith("operator: WOB")
    assist.update(MS, 1.0, told_friction(WELL), ZETA, 1.0)
    assert assist.command == pytest.approx(1.2 * W0)


def test_the_drillers_wob_is_refused_when_off_or_out_of_range():
    assert "mode is off" in _assist().set_driller(W0)[0]
    for bad in (0.0, -5.0, math.nan, 1e9):
        assert "refused" in _assist(mode="command").set_driller(bad)[0]


def test_a_drawworks_that_stops_answering_gives_the_wob_back_to_the_driller():
    assist = _assist(mode="command", answer_timeout_s=2.0, rate_n_s=1e6)
    friction = told_friction(WELL)
    assist.observe(W0, 0)
    t = 0
    events: list[str] = []
    for _ in range(400):  # the drawworks's status stops: it never left W0
        t += 10 * MS
        events += assist.update(t, 0.01, friction, ZETA, 2.5)
    assert any("drawworks not answering" in e for e in events)
    assert not assist.commanding and assist.command == W0
    assert assist.lowest_request(friction, ZETA) == 0.0  # the speed law on its own
    for _ in range(10):  # its status is back: the WOB stays the driller's
        t += 10 * MS
        assist.observe(W0, t)
        assist.update(t, 0.01, friction, ZETA, 2.5)
    assert not assist.commanding
    events = assist.set_driller(W0)  # the driller sets the WOB: commanded again
    assert any("commanded again" in e for e in events) and assist.commanding


def _wob_log(tmp_path, rows):
    path = tmp_path / "wob.csv"
    path.write_text("t_s,wob_n\n" + "".join(f"{t!r},{w!r}\n" for t, w in rows))
    return str(path)


def test_a_logged_wob_is_the_drillers_setpoint_until_a_writer_takes_it(tmp_path):
    log = _wob_log(tmp_path, [(100.0, 0.8 * W0), (110.0, 1.2 * W0)])  # t from the run's start
    dw = Drawworks(DrawworksSettings(enabled=True, wob_log=log), WELL)
    dw.follow_log(-1.0)
    assert dw.target == pytest.approx(0.8 * W0)  # held before its first sample
    dw.follow_log(5.0)
    assert dw.target == pytest.approx(W0) and dw.driller == pytest.approx(W0)
    dw.command(0.5 * W0, dw.driller)
    dw.follow_log(10.0)
    assert dw.target == 0.5 * W0 and dw.driller == pytest.approx(1.2 * W0)
    dw.release()
    assert dw.target == pytest.approx(1.2 * W0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t_s,wob\n0,1\n1,2\n", "has no column wob_n"),
        ("t_s,wob_n\n0,1\n", "two finite rows"),
        ("t_s,wob_n\n1,1\n0,2\n", "t_s does not rise"),
        ("t_s,wob_n\n0,x\n1,2\n", "cannot read"),
    ],
)
def test_a_wob_log_that_cannot_be_replayed_is_refused_naming_the_key(tmp_path, text, message):
    path = tmp_path / "wob.csv"
    path.write_text(text)
    with pytest.raises(SettingsError, match=f"drawworks.wob_log: .*{message}"):
        DrawworksSettings(enabled=True, wob_log=str(path))
    with pytest.raises(SettingsError, match=r"drawworks\.wob_log: cannot read"):
        DrawworksSettings(enabled=True, wob_log=str(tmp_path / "none.csv"))
    with pytest.raises(SettingsError, match=r"drawworks.wob_log: needs the drawworks"):
        DrawworksSettings(enabled=False, wob_log=str(path))
