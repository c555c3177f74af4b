"""The router's audit: every put its access policy refuses, and every refusal and change
of writer at the top drive, as a log line naming the certificate identity behind it.

Zenoh's access control decides each message by the sender's certificate common name and
reports the decision in its trace log, one line a message (``Using cached result: <zid>
is unauthorized to Put (ingress) on <key>``, the session's certificate named when its
permissions were worked out).  :class:`DecisionReader` reads those lines;
:class:`Audit` turns the decisions and the gateway's lease
(:class:`~rigkit.wire.TopDriveLease`, every 0.1 s) into the audit:

* every session, when first seen: its certificate's common name;
* a refused put or subscription: the identity, its session id, the action and the key;
  the first of each (identity, action, key) at once, then a count every
  ``REPEAT_S``;
* the first top-drive command from each session, and a warning while two sessions put
  top-drive commands at once;
* the gateway's refusals (its ``refused`` count rising; at most a line every
  ``WINDOW_S``) and every change of the lease's holder, with the identities that put
  top-drive commands in the last ``WINDOW_S``.  The gateway knows a command's signed
  writer id, the router its certificate; the holder's identity is the one session that
  commanded when the writer took the lease.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from rigkit.wire import KEY_COMMAND, LEASE_DEADMAN, LEASE_STATES, TopDriveLease

ACL_TARGET = "zenoh::net::routing::interceptor::access_control"
REPEAT_S = 10.0
WINDOW_S = 1.0

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_VERDICT = (
    r"is (?P<verdict>authorized|unauthorized) to (?P<action>.+?) "
    r"\((?P<flow>ingress|egress)\) on (?P<key>\S+)"
)
_FULL = re.compile(r"(?P<zid>[0-9a-f]+) on (?P<subject>\S+) " + _VERDICT)
_CACHED = re.compile(r"Using cached result: (?P<zid>[0-9a-f]+) " + _VERDICT)
_CACHING = re.compile(r"ACL \((?:ingress|egress)\): caching permissions for `(?P<key>[^`]+)`")
_THREAD = re.compile(r"ThreadId\((\d+)\)")
_COMMON_NAME = re.compile(r"CertCommonName\(([^)]*)\)")
_CACHED_BYTES = b"Using cached result: "
_UNAUTHORIZED_BYTES = b" is unauthorized to "
_COMMAND_PUT_BYTES = f"Put (ingress) on {KEY_COMMAND}".encode()


@dataclass(frozen=True)
class Decision:
    """One access-control decision of the router's on a message."""

    zid: str
    identity: str  # the certificate's common name, or "no certificate"
    allowed: bool
    action: str  # "Put", "Declare/Undeclare Subscriber", ...
    flow: str  # "ingress" (from the client) or "egress" (to it)
    key: str

    @property
    def who(self) -> str:
        return f"{self.identity} (session {self.zid[:8]})"


@dataclass
class DecisionReader:
    """Reads Zenoh's access-control trace: the decisions on messages, and, from the
    permissions Zenoh works out for each session and key ahead of its messages (a burst
    of lines after ``caching permissions for``, one per kind of message, each naming the
    session's certificate), who each session is."""

    identities: dict[str, str] = field(default_factory=dict)  # zid: common name
    _caching: dict[str, str] = field(default_factory=dict)  # thread: key it works out

    @staticmethod
    def wanted(line: bytes) -> bool:
        """Whether ``line`` may matter to the audit, by a test cheaper than :meth:`read`:
        an allowed message on a key other than the top-drive command's does not."""
        if _CACHED_BYTES not in line or _UNAUTHORIZED_BYTES in line:
            return True
        return _COMMAND_PUT_BYTES in line

    def read(self, line: str) -> tuple[Decision | None, str | None]:
        """The decision on a message ``line`` reports (or None), and the zid of a session
        seen for the first time (or None)."""
        line = _ANSI.sub("", line)
        thread_found = _THREAD.search(line)
        thread = thread_found[1] if thread_found else ""
        if caching := _CACHING.search(line):
            self._caching[thread] = caching["key"]
            return None, None
        if full := _FULL.search(line):
            name = _COMMON_NAME.search(full["subject"])
            new = None if full["zid"] in self.identities else full["zid"]
            self.identities[full["zid"]] = name[1] if name else "no certificate"
            if self._caching.get(thread) == full["key"]:
                return None, new  # worked out ahead, not a message
            self._caching.pop(thread, None)
            return self._decision(full), new
        self._caching.pop(thread, None)
        if cached := _CACHED.search(line):
            return self._decision(cached), None
        return None, None

    def _decision(self, found: re.Match[str]) -> Decision:
        return Decision(
            zid=found["zid"],
            identity=self.identities.get(found["zid"], "an unknown session"),
            allowed=found["verdict"] == "authorized",
            action=found["action"],
            flow=found["flow"],
            key=found["key"],
        )


@dataclass
class _Repeats:
    first_s: float
    count: int = 0


@dataclass
class Audit:
    """What the router logs of the decisions and leases it is shown (see the module)."""

    commanders: dict[str, tuple[str, float]] = field(default_factory=dict)  # zid: who, last
    refusals: dict[tuple[str, str, str, str], _Repeats] = field(default_factory=dict)
    holder: tuple[int, int] | None = None
    holder_who: str | None = None
    refused: int = 0
    deadman: bool = False
    _unlogged: int = 0
    _refusal_logged_s: float = -math.inf

    def decision(self, d: Decision, now_s: float) -> list[tuple[str, str]]:
        """The (level, line) pairs to log for ``d``, seen at ``now_s``."""
        if not d.allowed:
            return self._refused_put(d, now_s)
        if d.flow != "ingress" or d.action != "Put" or d.key != KEY_COMMAND:
            return []
        first = d.zid not in self.commanders
        self.commanders[d.zid] = (d.who, now_s)
        if not first:
            return []
        lines = [("INFO", f"top-drive commands from {d.who}")]
        others = [who for zid, who in self._recent(now_s).items() if zid != d.zid]
        if others:
            lines.append(
                ("WARNING", f"two sessions put top-drive commands: {d.who} and {', '.join(others)}")
            )
        return lines

    def _refused_put(self, d: Decision, now_s: float) -> list[tuple[str, str]]:
        key = (d.identity, d.action, d.flow, d.key)
        seen = self.refusals.get(key)
        if seen is None:
            self.refusals[key] = _Repeats(now_s)
            text = f"refused: {d.who} may not {d.action} ({d.flow}) on {d.key}"
            return [("WARNING", text)]
        seen.count += 1
        if now_s - seen.first_s < REPEAT_S:
            return []
        self.refusals[key] = _Repeats(now_s)
        return [_repeated(key, seen, now_s)]

    def flush(self, now_s: float) -> list[tuple[str, str]]:
        """The refusals counted and not yet logged (when the router stops)."""
        lines = [_repeated(k, seen, now_s) for k, seen in self.refusals.items() if seen.count]
        for seen in self.refusals.values():
            seen.count = 0
        if self._unlogged:
            lines.append(self._gateway_refusals(self._senders(self._recent(now_s))))
        return lines

    def _gateway_refusals(self, senders: str) -> tuple[str, str]:
        fresh, self._unlogged = self._unlogged, 0
        text = (
            f"top drive refused {fresh} command(s) ({self.refused} in all); holder "
            f"{self.holder_who or 'none'}; commands from {senders}"
        )
        return "WARNING", text

    @staticmethod
    def _senders(recent: dict[str, str]) -> str:
        return ", ".join(recent.values()) or "no session"

    def _recent(self, now_s: float) -> dict[str, str]:
        return {
            zid: who for zid, (who, last) in self.commanders.items() if now_s - last <= WINDOW_S
        }

    def lease(self, lease: TopDriveLease, now_s: float) -> list[tuple[str, str]]:
        """The (level, line) pairs to log for the gateway's ``lease``, seen at ``now_s``."""
        lines: list[tuple[str, str]] = []
        recent = self._recent(now_s)
        senders = self._senders(recent)
        holder = (lease.writer, lease.epoch)
        if lease.writer != 0 and holder != self.holder:
            taken = ""
            if self.holder is not None:
                taken = f", taken from writer {self.holder[0]} epoch {self.holder[1]}"
                taken += f" ({self.holder_who})"
            self.holder = holder
            self.holder_who = next(iter(recent.values())) if len(recent) == 1 else "unknown"
            level = "WARNING" if taken else "INFO"
            text = f"top drive: writer {lease.writer} epoch {lease.epoch} holds the lease"
            lines.append((level, f"{text}{taken}; commands from {senders}"))
        if lease.refused > self.refused:
            self._unlogged += lease.refused - self.refused
            self.refused = lease.refused
            if now_s - self._refusal_logged_s >= WINDOW_S:
                lines.append(self._gateway_refusals(senders))
                self._refusal_logged_s = now_s
        deadman = lease.state == LEASE_DEADMAN
        if deadman != self.deadman:
            self.deadman = deadman
            state = LEASE_STATES[lease.state]
            lines.append(("WARNING" if deadman else "INFO", f"top drive: lease {state}"))
        return lines


def _repeated(key: tuple[str, str, str, str], seen: _Repeats, now_s: float) -> tuple[str, str]:
    identity, action, flow, on = key
    text = (
        f"refused {seen.count} more: {identity} {action} ({flow}) on {on} "
        f"in {now_s - seen.first_s:.1f} s"
    )
    return "WARNING", text
