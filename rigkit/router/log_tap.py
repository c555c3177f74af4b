"""Zenoh's log, read back by the process that writes it.

Zenoh's Rust core writes its log to the process's standard output (file descriptor 1),
out of Python's reach.  :class:`StdoutTap` puts a pipe in its place: a thread reads it,
hands every line of one log target to a callback, sends the lines of the rest of Zenoh's
log to standard error (the service's log: a supervisor that reads standard output only
for ``READY`` would otherwise stop reading a pipe that fills) and passes every other line
(the service's own ``READY``) on to the real standard output unchanged.  The pipe is made
large, so that a slow moment of the thread does not hold up the writer.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import re
import sys
import threading
import time
from collections.abc import Callable

log = logging.getLogger(__name__)

PIPE_BYTES = 1 << 20
BATCH_S = 0.02  # lines gather in the pipe between reads: one wake-up per batch
_F_SETPIPE_SZ = getattr(fcntl, "F_SETPIPE_SZ", 1031)


class StdoutTap:
    """Lines of standard output containing ``marker`` are taken: those ``wanted`` go to
    ``on_line``, the others are dropped; the rest pass."""

    def __init__(
        self,
        marker: bytes,
        on_line: Callable[[str], None],
        wanted: Callable[[bytes], bool] = lambda line: True,
        to_stderr: re.Pattern[bytes] | None = None,
    ):
        self.marker = marker
        self.on_line = on_line
        self.wanted = wanted
        self.to_stderr = to_stderr
        self.passed = os.dup(1)
        read, write = os.pipe()
        with contextlib.suppress(OSError):  # a smaller pipe still works, only sooner full
            fcntl.fcntl(write, _F_SETPIPE_SZ, PIPE_BYTES)
        os.dup2(write, 1)
        os.close(write)
        self._read = read
        self._thread = threading.Thread(target=self._pump, name="stdout-tap", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        rest = b""
        while chunk := os.read(self._read, PIPE_BYTES):
            lines = (rest + chunk).split(b"\n")
            rest = lines.pop()
            self._route(lines, b"\n")
            time.sleep(BATCH_S)
        self._route([rest] if rest else [], b"")
        os.close(self._read)

    def _route(self, lines: list[bytes], end: bytes) -> None:
        """Each line taken, to standard error (Zenoh's other lines) or passed on; ``end``
        after the last of each stream's (a last line the writer never ended stays so)."""
        out: dict[int | None, list[bytes]] = {None: [], 2: []}
        for line in lines:
            if not self._taken(line):
                out[2 if self._diverted(line) else None].append(line)
        for fd, kept in out.items():
            if kept:
                self._pass(b"\n".join(kept) + end, fd)

    def _diverted(self, line: bytes) -> bool:
        return self.to_stderr is not None and self.to_stderr.search(line) is not None

    def _pass(self, data: bytes, fd: int | None = None) -> None:
        with contextlib.suppress(OSError):  # the stream closed: nobody reads it
            os.write(self.passed if fd is None else fd, data)

    def _taken(self, line: bytes) -> bool:
        if self.marker not in line:
            return False
        if not self.wanted(line):
            return True
        try:
            self.on_line(line.decode(errors="replace"))
        except Exception:  # the audit must never stop the pipe: the writer would block
            log.exception("the log tap's reader failed on a line")
        return True

    def close(self) -> None:
        """Standard output back to where it was, once every line written has been read."""
        sys.stdout.flush()
        os.dup2(self.passed, 1)  # the pipe's last writer closed: the thread reads to its end
        self._thread.join(timeout=5.0)
        os.close(self.passed)
