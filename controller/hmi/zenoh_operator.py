"""The operator model on Zenoh: actions on ``stickslip/operator/action`` (a JSON object,
as the web HMI's ``/api/action``: ``{"setpoint": 5.0}``, ``{"engage": false}``,
``{"law": "paper"}``, ``{"acknowledge": "all"}``, speeds in rad/s) and the status on
``stickslip/operator/status`` (JSON, every status period).

On a rig's router only the ``operators`` role (the HMI's certificate) may put actions
(:mod:`rigkit.router.access`).  A malformed or refused action is counted and
said in an event, never raised.
"""

from __future__ import annotations

import json
from typing import Any

from controller.hmi.board import StatusBoard, json_safe
from controller.operator import action_from
from rigkit.settings import SettingsError
from rigkit.transport.channel import Channel

MAX_ACTION_BYTES = 4096


class ZenohOperator:
    def __init__(self, actions: Channel[bytes], status: Channel[bytes], board: StatusBoard):
        self.actions = actions
        self.status_channel = status
        self.board = board
        self.malformed = 0
        self.refused = 0

    def poll(self) -> list[str]:
        """Take the waiting actions (the board queues them, or its inbox the refusals,
        which the loop counts and logs as every interface's); no events of its own."""
        while (payload := self.actions.recv(0.0)) is not None:
            try:
                if len(payload) > MAX_ACTION_BYTES:
                    raise SettingsError(f"over {MAX_ACTION_BYTES} bytes")
                action = action_from(json.loads(payload))
            except (ValueError, SettingsError, TypeError) as exc:
                self.malformed += 1
                self.board.inbox.refuse("a malformed action", str(exc), "zenoh")
                continue
            if self.board.submit(action, "zenoh") is not None:
                self.refused += 1
        return []

    def publish(self, status: dict[str, Any]) -> None:
        self.status_channel.send(json.dumps(json_safe(status), allow_nan=False).encode())
