"""Reading ``.rrd`` files back with the Rerun SDK: scalar series and text events."""

from __future__ import annotations

import os
import re
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rigkit.telemetry import TIMELINE


@dataclass
class RrdContents:
    recording_ids: list[str] = field(default_factory=list)
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    events: list[tuple[int, str, str, str]] = field(default_factory=list)  # t_ns, path, level, text
    damaged: list[dict[str, object]] = field(default_factory=list)  # files read up to a tear


MESSAGE_HEADER_BYTES = 16  # an RRD message's kind and length, before its payload
_TORN = re.compile(r"start (\d+), length \d+\) exceeds file size")


def readable_copy(path: Path, folder: Path) -> tuple[Path, int]:
    """The longest prefix of a torn file (a crash, a full disk, a copy cut short) that
    the reader accepts, as a copy in ``folder`` (the evidence stays as it is), and its
    length.  The reader names where the first incomplete message starts."""
    from rerun.chunk import RrdReader

    data = path.read_bytes()
    end = len(data)
    for _ in range(100):
        copy = folder / path.name
        copy.write_bytes(data[:end])
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="RRD file has no footer")
                reader = RrdReader(str(copy))
            list(reader.recordings())
            for _ in reader.stream().to_chunks():
                pass
            return copy, end
        except RuntimeError as exc:
            match = _TORN.search(str(exc))
            if match is None or int(match.group(1)) - MESSAGE_HEADER_BYTES >= end:
                raise
            end = int(match.group(1)) - MESSAGE_HEADER_BYTES
    raise RuntimeError(f"{path}: too many torn messages")


def read_rrd(path: str | Path, into: RrdContents | None = None) -> RrdContents:
    """Every scalar series (t_ns, values sorted by time) and event of one file.

    The file is scanned from start to end, so files with and without a footer read alike.
    A torn file (cut short by a crash, a full disk or a copy) is read up to its first
    incomplete message, and listed in ``damaged``.
    """
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    out = into if into is not None else RrdContents()
    try:
        _read_into(Path(path), out)
    except RuntimeError as exc:
        if _TORN.search(str(exc)) is None:
            raise
        with tempfile.TemporaryDirectory() as folder:
            copy, length = readable_copy(Path(path), Path(folder))
            _read_into(copy, out)
        total = Path(path).stat().st_size
        out.damaged.append({"path": str(path), "bytes_read": length, "bytes_total": total})
    return out


def _read_into(path: Path, out: RrdContents) -> None:
    import pyarrow as pa
    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        # a file may have no footer (trace.write_footer = false, or torn); a scan reads both
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        reader = RrdReader(str(path))
    recordings = [e.recording_id for e in reader.recordings()]
    chunks = list(reader.stream().to_chunks())  # whole, or the file is torn: nothing taken
    out.recording_ids += recordings
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in chunks:
        if chunk.is_static or TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        t = batch.column(names.index(TIMELINE)).cast(pa.int64()).to_numpy()
        entity = chunk.entity_path.lstrip("/")
        if "Scalars:scalars" in names:
            values = batch.column(names.index("Scalars:scalars")).flatten().to_numpy()
            parts.setdefault(entity, []).append((t, values))
        elif "TextLog:text" in names:
            texts = batch.column(names.index("TextLog:text")).flatten().to_pylist()
            levels = (
                batch.column(names.index("TextLog:level")).flatten().to_pylist()
                if "TextLog:level" in names
                else [""] * len(texts)
            )
            out.events += [
                (int(a), entity, str(lv), str(tx))
                for a, lv, tx in zip(t, levels, texts, strict=True)
            ]
    for entity, blocks in parts.items():
        if entity in out.series:  # the same entity in an earlier file, e.g. a rotated one
            blocks.insert(0, out.series[entity])
        t = np.concatenate([b[0] for b in blocks])
        v = np.concatenate([b[1] for b in blocks])
        order = np.argsort(t, kind="stable")
        out.series[entity] = (t[order], v[order])
    out.events.sort()
