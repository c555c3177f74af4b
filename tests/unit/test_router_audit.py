"""The router's audit read from Zenoh's access-control trace as Zenoh writes it: who each
session is, which messages were refused, and the gateway's lease told with the
identities behind it."""

from __future__ import annotations

import os

from rigkit.router.audit import ACL_TARGET, REPEAT_S, Audit, Decision, DecisionReader
from rigkit.router.log_tap import StdoutTap
from rigkit.wire import KEY_COMMAND, KEY_SURFACE, LEASE_DEADMAN, LEASE_HELD, TopDriveLease

ZID_HMI = "31e128118327a666b1b147992e176453"
ZID_CTL = "d15bda617e0c5077d48242f036fc63ad"


def _line(thread: int, text: str) -> str:
    """A trace line as Zenoh writes it, colours and all."""
    return (
        f"\x1b[2m2026-12-24T17:43:04.372031Z\x1b[0m \x1b[35mTRACE\x1b[0m rx-1 "
        f"ThreadId({thread:02d}) \x1b[2m{ACL_TARGET}\x1b[0m\x1b[2m:\x1b[0m {text}"
    )


def _worked_out(zid: str, name: str, verdict: str, action: str, key: str) -> str:
    subject = f"Interface(lo)+CertCommonName({name})+Transport(Tls)+{zid}"
    return f"{zid} on {subject} is {verdict} to {action} (ingress) on {key}"


def _caching_burst(thread: int, zid: str, name: str, key: str) -> list[str]:
    lines = [_line(thread, f"ACL (ingress): caching permissions for `{key}` ...")]
    for action in ("Query", "Reply", "Put", "Delete", "Declare/Undeclare Subscriber"):
        lines.append(_line(thread, _worked_out(zid, name, "unauthorized", action, key)))
    return lines


def test_permissions_worked_out_ahead_name_the_session_and_are_no_message():
    reader = DecisionReader()
    found = [reader.read(line) for line in _caching_burst(9, ZID_HMI, "hmi", KEY_COMMAND)]
    assert all(decision is None for decision, _ in found)
    assert [new for _, new in found if new] == [ZID_HMI]
    assert reader.identities == {ZID_HMI: "hmi"}
    cached = _line(
        9, f"Using cached result: {ZID_HMI} is unauthorized to Put (ingress) on {KEY_COMMAND}"
    )
    decision, new = reader.read(cached)
    assert new is None
    assert decision == Decision(ZID_HMI, "hmi", False, "Put", "ingress", KEY_COMMAND)
    assert decision.who == "hmi (session 31e12811)"


def test_a_decision_outside_a_burst_is_a_message_and_an_unknown_session_is_said_so():
    reader = DecisionReader()
    burst = _caching_burst(9, ZID_HMI, "hmi", KEY_SURFACE)
    for line in burst[:3]:
        reader.read(line)
    # another thread's uncached put in the middle of thread 9's burst: a message
    uncached = _line(11, _worked_out(ZID_CTL, "controller", "authorized", "Put", KEY_COMMAND))
    decision, new = reader.read(uncached)
    assert decision is not None and decision.allowed and decision.identity == "controller"
    assert new == ZID_CTL
    assert all(reader.read(line)[0] is None for line in burst[3:])
    stranger = "0123456789abcdef0123456789abcdef"
    decision, _ = reader.read(
        _line(9, f"Using cached result: {stranger} is authorized to Put (ingress) on {KEY_SURFACE}")
    )
    assert decision is not None and decision.identity == "an unknown session"
    assert reader.read(_line(9, "Access control is enabled")) == (None, None)


def _put(zid: str, name: str, key: str = KEY_COMMAND, allowed: bool = True) -> Decision:
    return Decision(zid, name, allowed, "Put", "ingress", key)


def test_a_refused_put_is_told_at_once_then_counted():
    audit = Audit()
    refused = _put(ZID_HMI, "hmi", allowed=False)
    assert audit.decision(refused, 0.0) == [
        ("WARNING", f"refused: hmi (session 31e12811) may not Put (ingress) on {KEY_COMMAND}")
    ]
    assert audit.decision(refused, 1.0) == [] and audit.decision(refused, 2.0) == []
    ((level, text),) = audit.decision(refused, REPEAT_S + 0.5)
    assert level == "WARNING" and text.startswith("refused 3 more: hmi Put (ingress)")
    audit.decision(refused, REPEAT_S + 1.0)
    assert audit.flush(REPEAT_S + 2.0)[0][1].startswith("refused 1 more: hmi")
    assert audit.flush(REPEAT_S + 3.0) == []


def test_two_sessions_commanding_and_an_impersonation_name_both_certificates():
    audit = Audit()
    ctl, rogue = _put(ZID_CTL, "controller"), _put(ZID_HMI, "controller")
    assert audit.decision(_put(ZID_CTL, "controller", KEY_SURFACE), 0.0) == []
    assert audit.decision(ctl, 0.0) == [
        ("INFO", "top-drive commands from controller (session d15bda61)")
    ]
    assert audit.decision(ctl, 0.01) == []
    ((level, taken),) = audit.lease(TopDriveLease(0, 1, 7, LEASE_HELD, 0), 0.1)
    assert level == "INFO"
    assert taken == (
        "top drive: writer 1 epoch 7 holds the lease; commands from controller (session d15bda61)"
    )
    lines = audit.decision(rogue, 0.2)
    assert lines[1] == (
        "WARNING",
        "two sessions put top-drive commands: controller (session 31e12811) and "
        "controller (session d15bda61)",
    )
    ((level, refused),) = audit.lease(TopDriveLease(0, 1, 7, LEASE_HELD, 5), 0.3)
    assert level == "WARNING" and refused.startswith(
        "top drive refused 5 command(s) (5 in all); holder controller (session d15bda61); "
        "commands from controller (session d15bda61), controller (session 31e12811)"
    )
    assert audit.lease(TopDriveLease(0, 1, 7, LEASE_HELD, 9), 0.4) == []  # within the second
    assert audit.flush(0.5)[-1][1].startswith("top drive refused 4 command(s) (9 in all)")


def test_a_takeover_and_the_deadman_are_warnings_naming_the_old_holder():
    audit = Audit()
    audit.decision(_put(ZID_CTL, "controller"), 0.0)
    audit.lease(TopDriveLease(0, 1, 7, LEASE_HELD, 0), 0.1)
    assert audit.lease(TopDriveLease(0, 1, 7, LEASE_DEADMAN, 0), 3.0) == [
        ("WARNING", "top drive: lease deadman")
    ]
    audit.decision(_put(ZID_HMI, "controller-b"), 3.5)
    (level, text), _ = audit.lease(TopDriveLease(0, 2, 1, LEASE_HELD, 0), 3.6)
    assert level == "WARNING"
    assert text == (
        "top drive: writer 2 epoch 1 holds the lease, taken from writer 1 epoch 7 "
        "(controller (session d15bda61)); commands from controller-b (session 31e12811)"
    )


def test_the_tap_takes_the_marked_lines_and_passes_the_rest(capfd):
    taken: list[str] = []
    tap = StdoutTap(b"MARK", taken.append)
    os.write(1, b"READY\nMARK one\nno mark\nMARK tw")
    os.write(1, b"o\nlast, unended")
    tap.close()
    assert taken == ["MARK one", "MARK two"]
    assert capfd.readouterr().out == "READY\nno mark\nlast, unended"


def test_the_rest_of_zenohs_log_goes_to_standard_error(capfd):
    import re

    taken: list[str] = []
    tap = StdoutTap(b"MARK", taken.append, to_stderr=re.compile(rb"\bzenoh[a-z_]*::"))
    os.write(1, b"READY\nWARN zenoh_transport::unicast: a peer left\nMARK x\n")
    os.write(1, b"WARN zenoh::net: last, unended")
    tap.close()
    captured = capfd.readouterr()
    assert captured.out == "READY\n" and taken == ["MARK x"]
    assert captured.err == (
        "WARN zenoh_transport::unicast: a peer left\nWARN zenoh::net: last, unended"
    )


def test_a_failing_reader_does_not_stop_the_tap(capfd):
    def fails(line: str) -> None:
        raise ValueError(line)

    tap = StdoutTap(b"MARK", fails)
    os.write(1, b"MARK bad\nafter\n")
    tap.close()
    captured = capfd.readouterr()
    assert captured.out == "after\n"
