"""The run's CAN bus recorded to a file (``hil run --can-log FILE``).

A python-can client on the run's bus (the CAN server's ``remote`` channel) hands every
frame to python-can's own writer for the file's suffix: ``.asc`` (Vector ASCII) or
``.blf`` (Vector binary logging format), both read back by ``can.LogReader`` and by the
tools of the field.  It joins the bus before the services start and leaves it after they
have stopped and before the bus does, so the file holds the whole run and is closed
cleanly (docs/wire.md shows how to decode it with cantools and ``rigkit/mwd.dbc``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

FORMATS = (".asc", ".blf")


class CaptureError(ValueError):
    """A capture that cannot be made (its message names the flag)."""


def check_capture_path(path: Path, transport: str) -> None:
    """Refuse, before anything starts, a capture that could not be written."""
    if transport != "can":
        raise CaptureError(
            f"--can-log records the CAN bus: it needs --transport can, not {transport}"
        )
    if path.suffix.lower() not in FORMATS:
        raise CaptureError(f"--can-log {path}: the file must end in .asc or .blf")
    existing = next(folder for folder in path.absolute().parents if folder.exists())
    if not existing.is_dir() or not os.access(existing, os.W_OK):
        raise CaptureError(f"--can-log {path}: cannot make a folder in {str(existing)!r}")
    if path.is_dir():
        raise CaptureError(f"--can-log {path}: is a folder")


class CanCapture:
    """Every frame on ``channel`` (python-can ``remote``, or another interface) written to
    ``path``."""

    def __init__(self, channel: str, path: Path, interface: str = "remote"):
        import can

        self.path = path
        self.frames = 0
        path.parent.mkdir(parents=True, exist_ok=True)  # as --out makes its folder
        self._bus: Any = can.Bus(interface=interface, channel=channel)
        self._writer: Any = can.Logger(str(path))
        self._notifier = can.Notifier(self._bus, [self._writer, self._count])

    def _count(self, message: Any) -> None:
        self.frames += 1

    def close(self) -> dict[str, Any]:
        """Stop listening, flush and close the file; what it holds."""
        self._notifier.stop()  # which stops, flushes and closes the writer too
        self._bus.shutdown()
        return {"path": str(self.path), "frames": self.frames}
