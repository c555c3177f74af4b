"""The controller on OPC UA (asyncua), where the rig's HMI and SCADA connect.

Address space, namespace ``urn:stickslip:controller``, under Objects/StickSlipController
(node ids ``ns=<i>;s=StickSlipController.<Name>``):

* writable (an authenticated ``operator`` only): ``Setpoint`` (the requested bit speed,
  Double, in ``hmi.units``, EURange the operator range), ``Engaged`` (Boolean: true
  engages, false hands the drive back) and ``WobSetpoint`` (the driller's weight on bit,
  Double, N; taken under ``[wob] advise`` and ``command``, refused under ``off``);
* read-only: ``SetpointApplied`` (the ramped request), ``BitSpeed`` and
  ``BitSpeedSource``, ``TopDriveSpeed``, ``TopDriveCommand``, ``CommandSource``,
  ``State``, ``StateReason``, ``Law``, ``SSI``, ``StickFraction``, ``StickSlipFloor``,
  ``MaxWobForRequest``, ``RequestFloor`` (the lowest request the law is given under
  ``[wob] command``), ``WeightOnBit`` (the hook load read), ``WobMode``, ``WobCommand``,
  ``MwdAge``, ``SurfaceAge``, ``ClockOffset``, ``ActiveAlarms`` (names),
  ``LastOperatorEvent``;
* the method ``Acknowledge(name)`` (an alarm's name or ``all``; operators only).

Each number carries ``EngineeringUnits`` (EUInformation, UNECE codes).  Alarms are OPC UA
events of ``AlarmConditionType`` on the controller object: one at every change of an
alarm's state, with ``ConditionName``, ``Severity``, ``Message``, ``ActiveState/Id``,
``AckedState/Id`` and ``Retain``.

Security: ``hmi.opcua_security = none`` (loopback bench) or ``sign_encrypt``
(Basic256Sha256 only, with the server's certificate and the client certificates it
trusts).  Anonymous sessions read and subscribe; writes and method calls need a user of
role ``operator`` from ``hmi.users_file`` (an unknown user or wrong password gets no
session at all).  A write out of range, of the wrong type or while refused is answered
with its status code (BadOutOfRange, BadTypeMismatch, BadInvalidArgument).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from pathlib import Path
from typing import Any, NoReturn

from asyncua import Server, ua
from asyncua.common.callback import CallbackType, ServerItemCallback
from asyncua.crypto.permission_rules import USER_TYPES, PermissionRuleset, User, UserRole
from asyncua.crypto.truststore import TrustStore
from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions
from asyncua.server.address_space import NodeData

from controller.hmi.address_space import cache_folder, initialised_server
from controller.hmi.board import BoardServer, StatusBoard
from controller.hmi.settings import HmiSettings
from controller.hmi.users import Users
from controller.operator import OperatorAction

log = logging.getLogger(__name__)
NAMESPACE = "urn:stickslip:controller"
APPLICATION_URI = "urn:stickslip:controller:opcua"
OBJECT = "StickSlipController"
UNECE = "http://www.opcfoundation.org/UA/units/un/cefact"
# unit: (UNECE common code, display name)
EU_CODES = {
    "rad/s": ("2A", "rad/s"),
    "rpm": ("M46", "r/min"),
    "s": ("SEC", "s"),
    "1": ("C62", "1"),
    "N": ("NEW", "N"),
}
WRITABLE = ("Setpoint", "Engaged", "WobSetpoint")
WRITE_REQUESTS = {
    ua.NodeId(ua.ObjectIds.WriteRequest_Encoding_DefaultBinary),
    ua.NodeId(ua.ObjectIds.CallRequest_Encoding_DefaultBinary),
}

# name: (status key, unit or None, variant type)
READ_ONLY: dict[str, tuple[str, str | None, ua.VariantType]] = {
    "SetpointApplied": ("setpoint_applied", "speed", ua.VariantType.Double),
    "BitSpeed": ("bit_speed", "speed", ua.VariantType.Double),
    "BitSpeedSource": ("bit_speed_source", None, ua.VariantType.String),
    "TopDriveSpeed": ("top_drive_speed", "speed", ua.VariantType.Double),
    "TopDriveCommand": ("top_drive_command", "speed", ua.VariantType.Double),
    "CommandSource": ("command_source", None, ua.VariantType.String),
    "State": ("state", None, ua.VariantType.String),
    "StateReason": ("state_reason", None, ua.VariantType.String),
    "Law": ("law", None, ua.VariantType.String),
    "SSI": ("ssi", "1", ua.VariantType.Double),
    "StickFraction": ("stick_fraction", "1", ua.VariantType.Double),
    "StickSlipFloor": ("stick_slip_floor_rad_s", "speed", ua.VariantType.Double),
    "MaxWobForRequest": ("max_wob_for_request_n", "N", ua.VariantType.Double),
    "RequestFloor": ("request_floor_rad_s", "speed", ua.VariantType.Double),
    "WeightOnBit": ("weight_on_bit_n", "N", ua.VariantType.Double),
    "WobMode": ("wob_mode", None, ua.VariantType.String),
    "WobCommand": ("wob_command_n", "N", ua.VariantType.Double),
    "MwdAge": ("mwd_age_s", "s", ua.VariantType.Double),
    "SurfaceAge": ("surface_age_s", "s", ua.VariantType.Double),
    "ClockOffset": ("clock_offset_s", "s", ua.VariantType.Double),
}


def eu_information(unit: str) -> ua.EUInformation:
    """EUInformation of a UNECE unit: UnitId is the code's characters, one byte each."""
    code, display = EU_CODES[unit]
    unit_id = 0
    for char in code:
        unit_id = (unit_id << 8) | ord(char)
    return ua.EUInformation(
        NamespaceUri=UNECE,
        UnitId=unit_id,
        DisplayName=ua.LocalizedText(display),
        Description=ua.LocalizedText(display),
    )


class OperatorRuleset(PermissionRuleset):
    """Anonymous (and viewer) sessions do everything a client does but write and call."""

    def __init__(self) -> None:
        everything = {ua.NodeId(t) for t in USER_TYPES}
        self._allowed = {
            UserRole.User: everything,
            UserRole.Anonymous: everything - WRITE_REQUESTS,
        }

    def check_validity(self, user: User, action_type_id: ua.NodeId, body: Any) -> bool:
        return action_type_id in self._allowed.get(user.role, set())


class UsersManager:
    """asyncua's user manager on :class:`~controller.hmi.users.Users`."""

    def __init__(self, users: Users):
        self.users = users

    def get_user(
        self,
        iserver: Any,
        username: str | None = None,
        password: str | None = None,
        certificate: Any = None,
    ) -> User | None:
        if username is None:
            return User(role=UserRole.Anonymous)
        user = self.users.authenticate(username, password)
        if user is None:
            log.warning("OPC UA: refused user %r (unknown, or a wrong password)", username)
            return None
        return User(role=UserRole.User if user.may_write else UserRole.Anonymous, name=user.name)


def _encoding(path: str) -> str:
    """PEM or DER, by the file's content (a ``.key`` or ``.crt`` says neither)."""
    with open(path, "rb") as file:
        return "pem" if file.read(11) == b"-----BEGIN " else "der"


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


class OpcUaServer(BoardServer):
    """Serves the board; :meth:`start` and :meth:`stop` on the HMI thread's event loop."""

    def __init__(self, settings: HmiSettings, board: StatusBoard, users: Users, rate_hz: float):
        super().__init__(settings, board, users, rate_hz)
        self._server: Server | None = None
        self.nodes: dict[str, Any] = {}
        self._updating = False
        self._task: asyncio.Task[None] | None = None
        self._alarm_seq = 0
        self.writes_refused = 0
        self._writer: str | None = None  # the user of the write being served, for the audit

    @property
    def server(self) -> Server:
        if self._server is None:
            raise RuntimeError("the OPC UA server is not started")
        return self._server

    async def start(self) -> None:
        s = self.settings
        server, made = await initialised_server(
            lambda: Server(user_manager=UsersManager(self.users)), cache_folder()
        )
        self._server = server
        log.info("OPC UA: the standard address space %s", made)
        server.set_endpoint(s.opcua_endpoint)
        server.set_server_name("stickslip controller")
        await server.set_application_uri(APPLICATION_URI)
        ruleset = OperatorRuleset()
        if s.opcua_security == "sign_encrypt":
            await server.load_certificate(s.opcua_certificate, _encoding(s.opcua_certificate))
            key = s.opcua_private_key
            await server.load_private_key(key, format=_encoding(key))
            policies = [ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt]
            trust = TrustStore([Path(p) for p in s.opcua_trusted_clients], [])
            await trust.load()
            options = (
                CertificateValidatorOptions.TRUSTED_VALIDATION
                | CertificateValidatorOptions.PEER_CLIENT
            )
            server.set_certificate_validator(CertificateValidator(options, trust))
        else:
            policies = [ua.SecurityPolicyType.NoSecurity]
        server.set_security_policy(policies, permission_ruleset=ruleset)
        server.set_identity_tokens([ua.AnonymousIdentityToken, ua.UserNameIdentityToken])
        server.subscribe_server_callback(CallbackType.PreWrite, self._writing)
        server.subscribe_server_callback(CallbackType.PostWrite, self._written)
        idx = await server.register_namespace(NAMESPACE)
        await self._build(idx)
        await server.start()
        self._task = asyncio.create_task(self._publish())

    async def _build(self, idx: int) -> None:
        obj = await self.server.nodes.objects.add_object(
            ua.NodeId(OBJECT, idx), ua.QualifiedName(OBJECT, idx)
        )
        self.object = obj
        speed = self.settings.units
        operator = self.board.operator
        f = self.settings.unit_factor

        async def variable(name: str, value: Any, vtype: ua.VariantType, unit: str | None) -> Any:
            node = await obj.add_variable(
                ua.NodeId(f"{OBJECT}.{name}", idx),
                ua.QualifiedName(name, idx),
                ua.Variant(value, vtype),
            )
            if unit is not None:
                await node.add_property(0, "EngineeringUnits", eu_information(unit))
            self.nodes[name] = node
            return node

        setpoint = await variable(
            "Setpoint", operator.min_setpoint_rad_s * f, ua.VariantType.Double, speed
        )
        await setpoint.add_property(
            0,
            "EURange",
            ua.Range(Low=operator.min_setpoint_rad_s * f, High=operator.max_setpoint_rad_s * f),
        )
        await variable("Engaged", True, ua.VariantType.Boolean, None)
        await variable("WobSetpoint", math.nan, ua.VariantType.Double, "N")
        for name in WRITABLE:
            await self.nodes[name].set_writable()
            self.server.iserver.aspace.set_attribute_value_setter(
                self.nodes[name].nodeid,
                ua.AttributeIds.Value,
                self._on_write,
            )
        for name, (_, unit, vtype) in READ_ONLY.items():
            default = "" if vtype == ua.VariantType.String else math.nan
            await variable(name, default, vtype, speed if unit == "speed" else unit)
        await variable("ActiveAlarms", [], ua.VariantType.String, None)
        await variable("LastOperatorEvent", "", ua.VariantType.String, None)
        await obj.add_method(
            ua.NodeId(f"{OBJECT}.Acknowledge", idx),
            ua.QualifiedName("Acknowledge", idx),
            self._acknowledge,
            [ua.VariantType.String],
            [ua.VariantType.String],
        )
        await self.server.nodes.server.write_attribute(
            ua.AttributeIds.EventNotifier, ua.DataValue(ua.Variant(1, ua.VariantType.Byte))
        )
        await obj.write_attribute(
            ua.AttributeIds.EventNotifier, ua.DataValue(ua.Variant(1, ua.VariantType.Byte))
        )
        self.alarm_events = await self.server.get_event_generator(
            ua.ObjectIds.AlarmConditionType, obj
        )

    def _writing(self, event: ServerItemCallback, _dispatcher: object) -> None:
        """Before a session's write: whose it is (asyncua serves it without a pause from
        here to :meth:`_on_write`, so no other session's write comes between)."""
        self._writer = getattr(event.user, "name", None)

    def _written(self, event: ServerItemCallback, _dispatcher: object) -> None:
        self._writer = None

    @property
    def _origin(self) -> str:
        """The interface and the user, as the audit trail names them: ``opcua:driller``."""
        return f"opcua:{self._writer}" if self._writer else "opcua"

    def _on_write(self, node: NodeData, attr: ua.AttributeIds, value: ua.DataValue) -> None:
        """A client's write of a writable node: checked, then queued for the loop."""
        if self._updating:  # the board's own update of the shown value
            node.attributes[attr].value = value
            return
        name = next(n for n in WRITABLE if node.nodeid == self.nodes[n].nodeid)
        raw = value.Value.Value if value.Value is not None else None
        if name in ("Setpoint", "WobSetpoint"):
            if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
                self._refuse_type(name, raw)
            if name == "Setpoint":
                action = OperatorAction(setpoint=float(raw) / self.settings.unit_factor)
            else:
                action = OperatorAction(wob_n=float(raw))
        else:
            if not isinstance(raw, bool):
                self._refuse_type(name, raw)
            action = OperatorAction(engage=raw)
        why = self.board.submit(action, self._origin)
        if why is not None:
            self.writes_refused += 1
            log.warning("OPC UA: refused %s: %s", action.describe(), why)
            code = (
                ua.StatusCodes.BadInvalidArgument
                if name == "Engaged"
                else ua.StatusCodes.BadOutOfRange
            )
            raise ua.UaStatusCodeError(code)
        node.attributes[attr].value = value

    def _refuse_type(self, name: str, raw: Any) -> NoReturn:
        self.writes_refused += 1
        self.board.inbox.refuse(f"a {name} write of {raw!r}", "wrong type", self._origin)
        raise ua.UaStatusCodeError(ua.StatusCodes.BadTypeMismatch)

    async def _acknowledge(self, parent: ua.NodeId, name: ua.Variant) -> list[ua.Variant]:
        text = name.Value if isinstance(name, ua.Variant) else name
        if not isinstance(text, str) or not text:
            return [ua.Variant("refused: give an alarm's name or all", ua.VariantType.String)]
        self.board.submit(OperatorAction(acknowledge=text), "opcua")
        return [ua.Variant(f"acknowledge {text}: queued", ua.VariantType.String)]

    async def _publish(self) -> None:
        """Every status period: the board's newest status into the nodes, and an event at
        each alarm change."""
        shown_version = -1
        f = self.settings.unit_factor
        while True:
            await asyncio.sleep(self.period_s)
            if self.board.version == shown_version:
                continue
            shown_version = self.board.version
            status = self.board.status()
            values: dict[str, ua.Variant] = {}
            for name, (key, unit, vtype) in READ_ONLY.items():
                raw = status.get(key)
                if vtype == ua.VariantType.String:
                    values[name] = ua.Variant("" if raw is None else str(raw), vtype)
                else:
                    scale = f if unit == "speed" else 1.0
                    values[name] = ua.Variant(_number(raw) * scale, vtype)
            values["Setpoint"] = ua.Variant(
                _number(status.get("setpoint_request")) * f, ua.VariantType.Double
            )
            values["Engaged"] = ua.Variant(
                bool(status.get("engaged", True)), ua.VariantType.Boolean
            )
            values["WobSetpoint"] = ua.Variant(
                _number(status.get("wob_setpoint_n")), ua.VariantType.Double
            )
            names = [str(a["name"]) for a in status.get("alarms", []) if a.get("active")]
            values["ActiveAlarms"] = ua.Variant(names, ua.VariantType.String)
            values["LastOperatorEvent"] = ua.Variant(
                str(status.get("operator", {}).get("last_event", "")), ua.VariantType.String
            )
            self._updating = True
            try:
                for name, variant in values.items():
                    await self.nodes[name].write_value(ua.DataValue(variant))
            finally:
                self._updating = False
            for seq, alarm in self.board.alarm_changes(self._alarm_seq):
                self._alarm_seq = seq
                await self._fire(alarm)

    async def _fire(self, alarm: dict[str, Any]) -> None:
        event = self.alarm_events.event
        event.ConditionName = alarm["name"]
        event.SourceName = OBJECT
        event.Severity = int(alarm.get("severity", 1))
        event.Message = ua.LocalizedText(
            f"{alarm['name']}: {alarm.get('state')}: {alarm.get('message', '')}"
        )
        active = bool(alarm.get("active"))
        acked = alarm.get("state") in ("normal", "acknowledged")
        setattr(event, "ActiveState/Id", active)
        setattr(event, "AckedState/Id", acked)
        event.Retain = alarm.get("state") != "normal"
        await self.alarm_events.trigger()

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
        if self._server is not None:
            clock = self._server.iserver.time_task  # asyncua's stop waits out its 1 s tick
            if clock is not None:
                clock.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await clock
                self._server.iserver.time_task = None
            await self._server.stop()
