"""The OPC UA server against asyncua's client: reads for everyone, writes only for an
operator, every write checked before it reaches the loop, units and alarms as the OPC UA
specifications say (UNECE codes in EUInformation, AlarmConditionType events)."""

from __future__ import annotations

import asyncio
import math

import pytest
from asyncua import Client, ua
from asyncua.ua.uaerrors import BadUserAccessDenied, UaStatusCodeError
from conftest import PASSWORDS, hmi_bench, status

from controller.operator import OperatorAction

pytestmark = [pytest.mark.network]

NS = "urn:stickslip:controller"


async def _node(client: Client, name: str):
    idx = await client.get_namespace_index(NS)
    return client.get_node(f"ns={idx};s=StickSlipController.{name}")


def _client(url: str, user: str | None = None) -> Client:
    client = Client(url)
    if user is not None:
        client.set_user(user)
        client.set_password(PASSWORDS.get(user, "wrong"))
    return client


async def _units(client: Client, name: str):
    node = await _node(client, name)
    return await (await node.get_child("0:EngineeringUnits")).read_value()


async def _object(client: Client):
    return client.get_node(ua.NodeId("StickSlipController", await client.get_namespace_index(NS)))


async def _write(client: Client, name: str, variant: ua.Variant) -> None:
    node = await _node(client, name)
    await node.write_value(ua.DataValue(variant))


def _double(value: float) -> ua.Variant:
    return ua.Variant(value, ua.VariantType.Double)


async def _read_when(client: Client, name: str, wanted, timeout: float = 2.0):
    node = await _node(client, name)
    deadline = asyncio.get_running_loop().time() + timeout
    while True:
        value = await node.read_value()
        if value == wanted or asyncio.get_running_loop().time() > deadline:
            return value
        await asyncio.sleep(0.02)


def test_anonymous_clients_read_the_status_and_cannot_write(bench):
    async def run():
        async with _client(bench.opcua_url) as client:
            assert await _read_when(client, "State", "active") == "active"
            assert await _read_when(client, "BitSpeed", 7.25) == 7.25
            assert await _read_when(client, "ClockOffset", 1.5) == 1.5
            with pytest.raises(BadUserAccessDenied):
                await _write(client, "Setpoint", _double(6.0))
            with pytest.raises(BadUserAccessDenied):
                await _write(client, "Engaged", ua.Variant(False, ua.VariantType.Boolean))
            obj = await _object(client)
            with pytest.raises(BadUserAccessDenied):
                await obj.call_method(await _node(client, "Acknowledge"), "all")

    asyncio.run(run())
    assert bench.inbox.drain() == []


def test_a_wrong_password_gets_no_session_and_a_viewer_cannot_write(bench):
    async def run():
        with pytest.raises(UaStatusCodeError):
            async with _client(bench.opcua_url, "nobody"):
                pass
        async with _client(bench.opcua_url, "visitor") as client:
            assert await _read_when(client, "Law", "product") == "product"
            with pytest.raises(BadUserAccessDenied):
                await _write(client, "Setpoint", _double(6.0))

    asyncio.run(run())
    assert bench.inbox.drain() == []


def test_an_operator_writes_the_setpoint_and_engaged_and_bad_values_are_refused(bench):
    async def run():
        async with _client(bench.opcua_url, "driller") as client:
            await _write(client, "Setpoint", _double(6.0))
            await _write(client, "Engaged", ua.Variant(False, ua.VariantType.Boolean))
            for bad, code in (
                (_double(500.0), ua.StatusCodes.BadOutOfRange),  # above max_setpoint 100
                (_double(0.1), ua.StatusCodes.BadOutOfRange),  # below min_setpoint 0.5
                (_double(math.nan), ua.StatusCodes.BadTypeMismatch),
                (_double(math.inf), ua.StatusCodes.BadTypeMismatch),
                (ua.Variant("fast", ua.VariantType.String), ua.StatusCodes.BadTypeMismatch),
            ):
                with pytest.raises(UaStatusCodeError) as refused:
                    await _write(client, "Setpoint", bad)
                assert refused.value.code == code
            with pytest.raises(UaStatusCodeError) as refused:
                await _write(client, "Engaged", _double(1.0))
            assert refused.value.code == ua.StatusCodes.BadTypeMismatch
            with pytest.raises(UaStatusCodeError):  # read-only for everyone
                await _write(client, "State", ua.Variant("active", ua.VariantType.String))

    asyncio.run(run())
    taken = [(s.action, s.origin) for s in bench.inbox.drain()]
    assert taken == [  # each write audited with the session's user
        (OperatorAction(setpoint=6.0), "opcua:driller"),
        (OperatorAction(engage=False), "opcua:driller"),
    ]
    refusals = bench.inbox.drain_refusals()
    assert refusals and all(origin == "opcua:driller" for _, origin in refusals)


def test_the_weight_on_bit_is_read_and_the_drillers_wob_written_under_wob_advise(bench):
    bench.board.post(
        status(
            wob_mode="advise",
            weight_on_bit_n=95000.0,
            wob_setpoint_n=97347.0,
            wob_command_n=97347.0,
            request_floor_rad_s=0.0,
            stick_slip_floor_rad_s=2.9,
            max_wob_for_request_n=180000.0,
        )
    )

    async def run():
        async with _client(bench.opcua_url, "driller") as client:
            shown = {
                name: await _read_when(client, name, wanted)
                for name, wanted in (
                    ("WobMode", "advise"),
                    ("WeightOnBit", 95000.0),
                    ("WobSetpoint", 97347.0),
                    ("WobCommand", 97347.0),
                    ("StickSlipFloor", 2.9),
                    ("MaxWobForRequest", 180000.0),
                )
            }
            newton = await _units(client, "WobSetpoint")
            await _write(client, "WobSetpoint", _double(80000.0))
            for bad, code in (
                (_double(-1.0), ua.StatusCodes.BadOutOfRange),
                (_double(math.nan), ua.StatusCodes.BadTypeMismatch),
                (ua.Variant(True, ua.VariantType.Boolean), ua.StatusCodes.BadTypeMismatch),
            ):
                with pytest.raises(UaStatusCodeError) as refused:
                    await _write(client, "WobSetpoint", bad)
                assert refused.value.code == code
            return shown, newton

    shown, newton = asyncio.run(run())
    assert shown == {
        "WobMode": "advise",
        "WeightOnBit": 95000.0,
        "WobSetpoint": 97347.0,
        "WobCommand": 97347.0,
        "StickSlipFloor": 2.9,
        "MaxWobForRequest": 180000.0,
    }
    assert newton.UnitId == (ord("N") << 16) | (ord("E") << 8) | ord("W")  # UNECE NEW
    taken = [(s.action, s.origin) for s in bench.inbox.drain()]
    assert taken == [(OperatorAction(wob_n=80000.0), "opcua:driller")]
    refused = [why for why, _ in bench.inbox.drain_refusals()]
    assert refused[0].endswith("outside (0, 5e+06] N") and "wrong type" in refused[1]


def test_the_drillers_wob_is_refused_with_wob_off(bench):
    async def run():
        async with _client(bench.opcua_url, "driller") as client:
            assert await _read_when(client, "WobMode", "off") == "off"
            with pytest.raises(UaStatusCodeError) as refused:
                await _write(client, "WobSetpoint", _double(80000.0))
            return refused.value.code

    bench.board.post(status(wob_mode="off"))
    assert asyncio.run(run()) == ua.StatusCodes.BadOutOfRange
    assert bench.inbox.drain() == []
    ((why, origin),) = bench.inbox.drain_refusals()
    assert "[wob] mode is off" in why and origin == "opcua:driller"


def test_units_are_unece_codes_and_the_setpoint_range_is_the_operator_range(bench):
    async def run():
        async with _client(bench.opcua_url) as client:
            setpoint = await _node(client, "Setpoint")
            eu = await (await setpoint.get_child("0:EngineeringUnits")).read_value()
            limits = await (await setpoint.get_child("0:EURange")).read_value()
            ssi = await _units(client, "SSI")
            return eu, limits, ssi

    eu, limits, ssi = asyncio.run(run())
    # OPC UA Part 8: UnitId packs the UNECE common code's characters, "2A" = rad/s
    assert eu.NamespaceUri == "http://www.opcfoundation.org/UA/units/un/cefact"
    assert eu.UnitId == 0x32 * 256 + 0x41
    assert eu.DisplayName.Text == "rad/s"
    assert (limits.Low, limits.High) == (0.5, 100.0)
    assert ssi.UnitId == (0x43 << 16) | (0x36 << 8) | 0x32  # "C62": one (dimensionless)


def test_speeds_in_rpm_when_the_driller_reads_rpm(tmp_path):
    with hmi_bench(tmp_path, units="rpm") as bench:

        async def run():
            async with _client(bench.opcua_url, "driller") as client:
                rpm = pytest.approx(7.25 * 60 / (2 * math.pi))
                shown = await _read_when(client, "BitSpeed", rpm)
                eu = await _units(client, "Setpoint")
                await _write(client, "Setpoint", _double(60.0))  # one turn a second
                return shown, eu

        shown, eu = asyncio.run(run())
        assert shown == pytest.approx(69.23, abs=0.01)  # 7.25 rad/s
        assert eu.UnitId == (ord("M") << 16) | (ord("4") << 8) | ord("6")  # UNECE M46, r/min
        (submitted,) = bench.inbox.drain()
        assert submitted.action.setpoint == pytest.approx(2 * math.pi)


class _Events:
    def __init__(self) -> None:
        self.received: list = []

    def event_notification(self, event) -> None:
        self.received.append(event)


def test_alarms_arrive_as_alarm_condition_events_and_are_acknowledged_by_an_operator(bench):
    alarm = {
        "name": "stick_slip",
        "severity": 700,
        "message": "stick-slip: severity or stuck share above the alarm limit",
        "state": "unacknowledged",
        "active": True,
    }

    async def run():
        async with _client(bench.opcua_url, "driller") as client:
            obj = await _object(client)
            handler = _Events()
            subscription = await client.create_subscription(50, handler)
            await subscription.subscribe_alarms_and_conditions(obj, ua.ObjectIds.AlarmConditionType)
            await asyncio.sleep(0.2)
            bench.board.post(status(alarms=[alarm], alarms_active=1))
            for _ in range(100):
                if handler.received:
                    break
                await asyncio.sleep(0.02)
            active = await _read_when(client, "ActiveAlarms", ["stick_slip"])
            answer = await obj.call_method(await _node(client, "Acknowledge"), "stick_slip")
            bench.board.post(status(alarms=[{**alarm, "state": "acknowledged"}], alarms_active=1))
            for _ in range(100):
                if len(handler.received) >= 2:
                    break
                await asyncio.sleep(0.02)
            return handler.received, active, answer

    events, active, answer = asyncio.run(run())
    assert active == ["stick_slip"]
    raised, acknowledged = events[:2]
    assert raised.ConditionName == "stick_slip" and raised.Severity == 700
    assert raised.EventType == ua.NodeId(ua.ObjectIds.AlarmConditionType)
    assert getattr(raised, "ActiveState/Id") is True
    assert getattr(raised, "AckedState/Id") is False
    assert getattr(acknowledged, "AckedState/Id") is True and acknowledged.Retain is True
    assert "queued" in answer
    (submitted,) = bench.inbox.drain()
    assert submitted.action == OperatorAction(acknowledge="stick_slip")
