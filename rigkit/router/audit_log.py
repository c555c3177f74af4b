"""The router's audit, wired: Zenoh's access-control trace read off the router's own
standard output (:mod:`rigkit.router.log_tap`) and the gateway's lease off the rig's
network, both into :class:`~rigkit.router.audit.Audit`, its lines into the router's log."""

from __future__ import annotations

import contextlib
import logging
import os
import re
import time
from typing import Any

from rigkit.router.audit import ACL_TARGET, Audit, DecisionReader
from rigkit.router.log_tap import StdoutTap
from rigkit.wire import KEY_LEASE, TopDriveLease, WireError

log = logging.getLogger("stickslip.router.audit")

_LEASE_MARK = f"{ACL_TARGET}: gateway lease "
ZENOH_LOG_LINE = re.compile(rb"\bzenoh[a-z_]*::")  # a line of Zenoh's log: its target
_MAX_LEASE_BYTES = 256  # a lease is 37 bytes; anything longer is malformed anyway


def trace_access_decisions() -> None:
    """Zenoh's log on, its access-control decisions at trace level, beside what
    ``RUST_LOG`` asks (warnings by default).  Once a process, before the session opens."""
    import zenoh

    asked = os.environ.get("RUST_LOG", "warn")
    os.environ["RUST_LOG"] = f"{asked},{ACL_TARGET}=trace"
    zenoh.init_log_from_env_or("warn")


class AuditLog:
    """Reads the decisions and the lease while open, both on the tap's one thread, in the
    order they happened; :meth:`close` stops both."""

    def __init__(self) -> None:
        self.audit = Audit()
        self.reader = DecisionReader()
        self._subscriber: Any = None
        self.malformed = 0
        self._tap = StdoutTap(
            ACL_TARGET.encode(), self._on_trace, self.reader.wanted, ZENOH_LOG_LINE
        )
        trace_access_decisions()

    def watch_lease(self, session: Any) -> None:
        """Subscribe to the gateway's lease on ``session`` (a ``zenoh.Session``)."""
        self._subscriber = session.declare_subscriber(KEY_LEASE, self._on_lease)

    def _on_trace(self, line: str) -> None:
        if (at := line.find(_LEASE_MARK)) >= 0:
            self._lease(bytes.fromhex(line[at + len(_LEASE_MARK) :].strip()))
            return
        decision, new = self.reader.read(line)
        if new is not None:
            log.info("session %s is %s", new[:8], self.reader.identities[new])
        if decision is not None:
            self._log(self.audit.decision(decision, time.monotonic()))

    def _on_lease(self, sample: Any) -> None:
        """A lease joins Zenoh's trace in the pipe (one write, under the pipe's atomic
        size): it is judged after the decisions on the commands that came before it."""
        payload = sample.payload.to_bytes()[:_MAX_LEASE_BYTES]
        os.write(1, f"{_LEASE_MARK}{payload.hex()}\n".encode())

    def _lease(self, payload: bytes) -> None:
        try:
            lease = TopDriveLease.decode(payload)
        except WireError as exc:
            self.malformed += 1
            if self.malformed == 1:
                log.warning("a malformed lease on %s (the rest counted): %s", KEY_LEASE, exc)
            return
        self._log(self.audit.lease(lease, time.monotonic()))

    @staticmethod
    def _log(lines: list[tuple[str, str]]) -> None:
        for level, text in lines:
            log.log(logging.getLevelName(level), "%s", text)

    def close(self) -> None:
        """The tap closed (after the session: its last lines are read) and what the audit
        still counts logged."""
        if self._subscriber is not None:
            with contextlib.suppress(Exception):  # gone with its session already
                self._subscriber.undeclare()
        self._tap.close()
        self._log(self.audit.flush(time.monotonic()))
