"""A trace a crash left torn, made whole: ``stickslip repair FILE.rrd ...``.

A service killed by SIGKILL (or a power cut) leaves its ``.rrd`` without the footer Rerun
writes on close, often with a last message cut short, and ``rerun rrd verify`` refuses it.
The repair keeps every complete message (the reader's prefix of the file, as
:func:`~hil.review.rrd.read_rrd` reads it), has Rerun's own ``rerun rrd merge`` write them
to a new file with its footer, checks that it verifies, and puts it in the file's place;
the torn original is kept beside it as ``NAME.torn.rrd``.  A file that verifies already is
left alone.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from hil.review.rrd import readable_copy


class RepairError(RuntimeError):
    """A file that is not a trace, or that Rerun cannot make whole."""


def rerun_binary() -> str:
    """The ``rerun`` command of this environment (beside its Python, as the services run)."""
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.is_file() else shutil.which("rerun")
    if found is None:
        raise RepairError("the rerun command (rerun-sdk) is not installed")
    return found


def verifies(path: Path) -> bool:
    """Whether ``rerun rrd verify`` accepts ``path``."""
    done = subprocess.run(
        [rerun_binary(), "rrd", "verify", str(path)], capture_output=True, text=True
    )
    return done.returncode == 0


def repair(path: Path) -> dict[str, Any]:
    """Make ``path`` whole (see the module's docstring); what was done, for the report."""
    if not path.is_file():
        raise RepairError(f"{path}: no such file")
    total = path.stat().st_size
    if verifies(path):
        return {"path": str(path), "status": "whole", "bytes": total}
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".repair-") as folder:
        try:
            prefix, kept = readable_copy(path, Path(folder))
        except RuntimeError as exc:
            raise RepairError(f"{path}: not a readable trace ({exc})") from None
        merged = Path(folder) / "merged.rrd"
        done = subprocess.run(
            [rerun_binary(), "rrd", "merge", str(prefix), "-o", str(merged)],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0 or not verifies(merged):
            said = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise RepairError(f"{path}: rerun could not make it whole ({said})")
        torn = path.with_name(path.stem + ".torn.rrd")
        path.rename(torn)
        merged.rename(path)
    return {
        "path": str(path),
        "status": "repaired",
        "bytes_kept": kept,
        "bytes_torn": total,
        "torn_kept_as": str(torn),
    }
