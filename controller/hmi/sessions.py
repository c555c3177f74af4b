"""The web HMI's sessions, and its guard against password guessing (OWASP ASVS v4,
chapters 2 and 3).

* A session ends after ``IDLE_S`` without a request and ``ABSOLUTE_S`` after its login at
  the latest (a drilling shift).
* Each user holds at most ``PER_USER`` sessions: a new login ends that user's own oldest,
  never another user's, so no number of viewer logins logs the driller out.
* ``FAILURES`` wrong passwords for one user name within ``WINDOW_S`` hold that name's
  logins back for ``HOLD_S``: a login then is refused at once, its password not even
  checked, and the refusal says when to try again.  Guessing slows to a handful of tries
  a minute, and the driller, who knows the password, waits half a minute at worst.
"""

from __future__ import annotations

import secrets
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from controller.hmi.users import User

IDLE_S = 15 * 60.0
ABSOLUTE_S = 12 * 3600.0
PER_USER = 8
FAILURES = 5
WINDOW_S = 60.0
HOLD_S = 30.0
NAMES = 1024  # user names whose failures are remembered (the oldest forgotten first)


@dataclass
class Session:
    user: User
    started: float
    last_seen: float


class Sessions:
    """Session tokens and login attempts; ``now`` is a monotonic clock in seconds."""

    def __init__(self, now: Callable[[], float] = time.monotonic):
        self.now = now
        self._sessions: dict[str, Session] = {}
        self._failures: dict[str, deque[float]] = {}
        self._held_until: dict[str, float] = {}

    def __len__(self) -> int:
        return len(self._sessions)

    def held_for(self, name: str) -> float:
        """Seconds until ``name`` may try a password again (0: now)."""
        return max(self._held_until.get(name, 0.0) - self.now(), 0.0)

    def failed(self, name: str) -> None:
        """A wrong password (or an unknown name) for ``name``."""
        now = self.now()
        if name not in self._failures and len(self._failures) >= NAMES:
            self._failures.pop(next(iter(self._failures)))
        recent = self._failures.setdefault(name, deque())
        recent.append(now)
        while recent and recent[0] < now - WINDOW_S:
            recent.popleft()
        if len(recent) >= FAILURES:
            self._held_until[name] = now + HOLD_S
            recent.clear()

    def open(self, user: User) -> str:
        """A new session for ``user`` (who has just given the right password)."""
        now = self.now()
        self._failures.pop(user.name, None)
        own = [t for t, s in self._sessions.items() if s.user.name == user.name]
        for token in own[: max(len(own) - PER_USER + 1, 0)]:  # oldest first
            del self._sessions[token]
        token = secrets.token_urlsafe(32)
        self._sessions[token] = Session(user, now, now)
        return token

    def user(self, token: str) -> User | None:
        """The user of a live session (the request keeps it alive), or None."""
        session = self._sessions.get(token)
        if session is None:
            return None
        now = self.now()
        if now - session.last_seen > IDLE_S or now - session.started > ABSOLUTE_S:
            del self._sessions[token]
            return None
        session.last_seen = now
        return session.user

    def close(self, token: str) -> None:
        self._sessions.pop(token, None)
