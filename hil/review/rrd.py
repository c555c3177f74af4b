"""Reading ``.rrd`` files back with the Rerun SDK: scalar series and text events."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller.telemetry import TIMELINE


@dataclass
class RrdContents:
    recording_ids: list[str] = field(default_factory=list)
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    events: list[tuple[int, str, str, str]] = field(default_factory=list)  # t_ns, path, level, text


def read_rrd(path: str | Path, into: RrdContents | None = None) -> RrdContents:
    """Every scalar series (t_ns, values sorted by time) and event of one file.

    The file is scanned from start to end, so files with and without a footer read alike.
    """
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    import pyarrow as pa
    from rerun.chunk import RrdReader

    out = into if into is not None else RrdContents()
    with warnings.catch_warnings():
        # the services write no footer (see TraceSettings.write_footer); a scan is what we do
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        reader = RrdReader(str(path))
    out.recording_ids += [e.recording_id for e in reader.recordings()]
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in reader.stream().to_chunks():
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
    return out
