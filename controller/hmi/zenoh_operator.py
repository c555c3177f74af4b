"""The operator model on Zenoh: actions on ``stickslip/operator/action`` and the status
on ``stickslip/operator/status`` (JSON, every status period).

An action is the web HMI's ``/api/action`` object (``{"setpoint": 5.0}``, ``{"engage":
false}``, ``{"law": "paper"}``, ``{"acknowledge": "all"}``, speeds in rad/s) signed by the
HMI that sends it, with the name of its user (:func:`rigkit.command_auth.signed_action`):
an unsigned, forged, replayed or stale one is refused, so on a bench too a process that
reaches the Zenoh port cannot act without the HMI's key.  On a rig's router only the
``operators`` role (the HMI's certificate) may put actions besides
(:mod:`rigkit.router.access`).  A malformed or refused action is counted and said in an
event naming the HMI and its user, never raised.
"""

from __future__ import annotations

import json
from typing import Any

from controller.hmi.board import StatusBoard, json_safe
from controller.operator import action_from
from rigkit.command_auth import ActionGate, UnauthenticatedActionError
from rigkit.settings import SettingsError
from rigkit.transport.channel import Channel

MAX_ACTION_BYTES = 4096


class ZenohOperator:
    def __init__(
        self,
        actions: Channel[bytes],
        status: Channel[bytes],
        board: StatusBoard,
        gate: ActionGate,
    ):
        self.gate = gate
        self.actions = actions
        self.status_channel = status
        self.board = board
        self.malformed = 0
        self.refused = 0

    def poll(self) -> list[str]:
        """Take the waiting actions (the board queues them, or its inbox the refusals,
        which the loop counts and logs as every interface's); no events of its own."""
        while (payload := self.actions.recv(0.0)) is not None:
            origin = "zenoh"  # until the signature names the HMI and its user
            try:
                if len(payload) > MAX_ACTION_BYTES:
                    raise SettingsError(f"over {MAX_ACTION_BYTES} bytes")
                fields, hmi, user = self.gate.open(json.loads(payload))
                origin = f"zenoh:{user}@{hmi}"
                action = action_from(fields)
            except UnauthenticatedActionError as exc:  # a ValueError: caught first
                self.refused += 1
                self.board.inbox.refuse("an unauthenticated action", str(exc), origin)
                continue
            except (ValueError, SettingsError, TypeError) as exc:
                self.malformed += 1
                self.board.inbox.refuse("a malformed action", str(exc), origin)
                continue
            if self.board.submit(action, origin) is not None:
                self.refused += 1
        return []

    def publish(self, status: dict[str, Any]) -> None:
        self.status_channel.send(json.dumps(json_safe(status), allow_nan=False).encode())
