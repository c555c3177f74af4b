"""A trace a crash left torn, made whole: ``stickslip repair FILE.rrd ...``.

A service killed by SIGKILL (or a power cut) leaves its ``.rrd`` without the footer Rerun
writes on close, often with a last message cut short, and ``rerun rrd verify`` refuses it.
The repair keeps every complete message (the reader's prefix of the file, as
:func:`~hil.review.rrd.read_rrd` reads it), has Rerun's own ``rerun rrd merge`` write them
to a new file with its footer, checks that it verifies, and puts it in the file's place;
the torn original is kept beside it as ``NAME.torn.rrd``.  A file that verifies already is
left alone.

The rows the service had not yet sent when it died are in its tail file, ``FILE.rrd.tail``
(:mod:`rigkit.trace_tail`): the repair adds those newer than the file's last of each
series (rows of a series the file lacks: those newer than its last row of any), in a
recording of the same id merged in with the rest; the tail is kept as
``NAME.torn.rrd.tail``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from hil.review.rrd import RrdContents, read_rrd, readable_copy
from rigkit.telemetry import APPLICATION_ID, TIMELINE
from rigkit.trace_tail import tail_path, tail_rows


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
        tail = tail_path(path)
        recovered = _tail_as_rrd(tail, read_rrd(prefix), Path(folder)) if tail.is_file() else None
        parts = [str(prefix)] + ([str(recovered[0])] if recovered else [])
        done = subprocess.run(
            [rerun_binary(), "rrd", "merge", *parts, "-o", str(merged)],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0 or not verifies(merged):
            said = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise RepairError(f"{path}: rerun could not make it whole ({said})")
        torn = path.with_name(path.stem + ".torn.rrd")
        path.rename(torn)
        merged.rename(path)
        if tail.is_file():
            tail.rename(tail_path(torn))
    return {
        "path": str(path),
        "status": "repaired",
        "bytes_kept": kept,
        "bytes_torn": total,
        "torn_kept_as": str(torn),
        "rows_from_tail": recovered[1] if recovered else 0,
    }


def _tail_as_rrd(tail: Path, held: RrdContents, folder: Path) -> tuple[Path, int] | None:
    """The tail's rows the file does not hold, as an ``.rrd`` of the trace's recording,
    and how many; None when it adds nothing.  A tail that does not read is refused."""
    import rerun as rr

    try:
        recording_id, series = tail_rows(tail)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RepairError(f"{tail}: {exc}") from None
    last_of_any = max((float(t[-1]) for t, _ in held.series.values() if len(t)), default=-1.0)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    out = folder / "tail.rrd"
    rec.save(str(out))
    added = 0
    for block in series:
        for j, entity in enumerate(block.paths):
            known = held.series.get(entity)
            after = float(known[0][-1]) if known is not None and len(known[0]) else last_of_any
            newer = block.t_ns > after
            if not newer.any():
                continue
            times = rr.TimeColumn(TIMELINE, duration=block.t_ns[newer].astype("timedelta64[ns]"))
            scalars = rr.Scalars.columns(scalars=block.values[newer, j])
            rec.send_columns(entity, indexes=[times], columns=scalars)
            added += int(newer.sum())
    rec.flush()
    rec.disconnect()
    return (out, added) if added else None
