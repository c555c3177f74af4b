"""The sd_notify protocol: READY=1, WATCHDOG=1, STOPPING=1 to $NOTIFY_SOCKET (no-op without it)."""

from __future__ import annotations

import _thread
import logging
import math
import os
import signal
import socket
import threading
import time
from typing import Any

log = logging.getLogger(__name__)
DEFAULT_WATCHDOG_INTERVAL_S = 0.5


class Notifier:
    def __init__(self, address: str | None = None):
        self.address = address if address is not None else os.environ.get("NOTIFY_SOCKET", "")
        self._sock: socket.socket | None = None
        if self.address:
            target = self.address
            if target.startswith("@"):
                target = "\0" + target[1:]
            self._target = target
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        watchdog_usec = os.environ.get("WATCHDOG_USEC", "")
        # systemd asks for a ping at least every WATCHDOG_USEC; ping twice as often
        self.watchdog_interval_s = (
            int(watchdog_usec) / 2e6 if watchdog_usec.isdigit() else DEFAULT_WATCHDOG_INTERVAL_S
        )
        self._last_ping = -math.inf

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def send(self, message: str) -> None:
        if self._sock is None:
            return
        try:
            self._sock.sendto(message.encode(), self._target)
        except OSError as exc:
            log.warning("sd_notify %r failed: %s", message, exc)

    def ready(self, status: str = "") -> None:
        self.send("READY=1" + (f"\nSTATUS={status}" if status else ""))

    def watchdog(self) -> None:
        self.send("WATCHDOG=1")

    def watchdog_if_due(self) -> None:
        """Called from inside the loop every tick: a stalled loop stops the pings."""
        now = time.monotonic()
        if now - self._last_ping >= self.watchdog_interval_s:
            self._last_ping = now
            self.watchdog()

    def stopping(self) -> None:
        self.send("STOPPING=1")

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


def install_stop_handlers(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set ``stop``; the loop then ends its tick and shuts down cleanly.

    A Python signal handler runs on the main thread between two bytecodes, possibly while
    that thread holds ``stop``'s own lock (inside ``stop.wait``): calling ``stop.set()``
    there would wait for that lock for ever.  The handler therefore hands ``set`` to a
    new bare thread, which takes no lock of the main thread's, and ignores both signals
    from then on, so that a burst of stop requests is met once.
    """

    def handler(signum: int, _frame: Any) -> None:
        ignore_stop_signals()
        _thread.start_new_thread(stop.set, ())

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def ignore_stop_signals() -> None:
    """Once a stop is under way (requested, or the loop has ended by itself), a stop
    request arriving now is already met.

    While the interpreter finalises it gives handled signals their default action back, so
    a SIGTERM in that window would turn a clean exit into death by signal; an ignored
    signal keeps its disposition, and the exit status stays 0.
    """
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def settle_memory() -> None:
    """After start-up: move every object made so far out of the garbage collector's view,
    so that collections during the loop are short (the loop allocates few objects)."""
    import gc

    gc.collect()
    gc.freeze()


def apply_scheduling(cpu_affinity: list[int], realtime_priority: int) -> None:
    """Pin the process to cores and/or run it SCHED_FIFO; a refusal is logged, not fatal."""
    if cpu_affinity:
        try:
            os.sched_setaffinity(0, set(cpu_affinity))
        except (OSError, ValueError) as exc:
            log.warning("cannot pin to cores %s: %s", cpu_affinity, exc)
    if realtime_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime_priority))
        except (OSError, PermissionError) as exc:
            log.warning("cannot use SCHED_FIFO %d: %s", realtime_priority, exc)
