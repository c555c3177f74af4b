"""The newest rows of a trace, kept where a SIGKILL cannot take them: ``FILE.rrd.tail``.

Rows reach the ``.rrd`` in column batches, every ``trace.flush_interval_s`` (a batch is an
Arrow chunk per entity: one a period would multiply the file's size), so a killed service
would lose up to that interval.  Each :class:`~rigkit.telemetry.SeriesBuffer` therefore
holds its rows in a memory-mapped file beside the trace, in two halves it alternates
between: the rows since its last batch, and that batch (which the SDK may not have
written yet).  A row stored there is in the kernel's page cache as it is stored, whatever
then becomes of the process, so a SIGKILL loses no row that was appended.  (A power cut
may: the pages reach the disk in the kernel's own time.)  A sink that closes deletes the
file; ``stickslip repair`` puts its rows back into a torn trace (:func:`tail_rows`).

Layout: one page of header, the JSON ``{"format", "version", "recording_id", "series":
[{"paths", "capacity", "offset"}]}`` padded with NULs; then each series' region, from
``offset``: ``int64 rows[2]``, ``int64 batch[2]`` (each half's batch number: the newer
half has the larger), ``int64 t[2][capacity]`` (ns), ``float64 values[2][capacity][n]``.
"""

from __future__ import annotations

import json
import mmap
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "stickslip-trace-tail"
VERSION = 1
HEADER_BYTES = mmap.PAGESIZE
SUFFIX = ".tail"


def tail_path(rrd_path: str | Path) -> Path:
    """Where the tail of the trace at ``rrd_path`` lives."""
    return Path(f"{rrd_path}{SUFFIX}")


def _region_bytes(capacity: int, columns: int) -> int:
    raw = 32 + 16 * capacity + 16 * capacity * columns
    return -(-raw // mmap.PAGESIZE) * mmap.PAGESIZE


class TailRegion:
    """One series' two halves, as arrays over the map (see the module's docstring)."""

    def __init__(self, buffer: mmap.mmap | memoryview, capacity: int, columns: int):
        self.map = buffer  # writable: the service's map; a memoryview: a tail read back
        self.rows = np.frombuffer(buffer, np.int64, 2, 0)
        self.batch = np.frombuffer(buffer, np.int64, 2, 16)
        self.t = np.frombuffer(buffer, np.int64, 2 * capacity, 32).reshape(2, capacity)
        self.values = np.frombuffer(
            buffer, np.float64, 2 * capacity * columns, 32 + 16 * capacity
        ).reshape(2, capacity, columns)


class TraceTail:
    """The tail file of one sink; :meth:`region` maps one series' rows into it."""

    def __init__(self, path: Path, recording_id: str):
        self.path = path
        self.recording_id = recording_id
        self._series: list[dict[str, object]] = []
        self._regions: list[TailRegion] = []
        self._fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.ftruncate(self._fd, HEADER_BYTES)
            self._write_header()
        except OSError:
            os.close(self._fd)
            raise

    def _write_header(self) -> None:
        header = {
            "format": FORMAT,
            "version": VERSION,
            "recording_id": self.recording_id,
            "series": self._series,
        }
        text = json.dumps(header).encode()
        if len(text) > HEADER_BYTES:
            raise OSError(f"trace tail header of {len(text)} bytes: more than a page")
        os.pwrite(self._fd, text.ljust(HEADER_BYTES, b"\0"), 0)

    def region(self, paths: Sequence[str], capacity: int) -> TailRegion:
        """The rows of a new series of ``paths``, ``capacity`` a half."""
        offset = os.fstat(self._fd).st_size
        size = _region_bytes(capacity, len(paths))
        os.ftruncate(self._fd, offset + size)
        region = TailRegion(mmap.mmap(self._fd, size, offset=offset), capacity, len(paths))
        self._series.append({"paths": list(paths), "capacity": capacity, "offset": offset})
        self._write_header()
        self._regions.append(region)
        return region

    def move(self, path: Path) -> None:
        """The trace went on in another file (a rotation): the tail follows its name."""
        os.replace(self.path, path)
        self.path = path

    def close(self) -> None:
        """The trace is whole: the tail is of no more use."""
        os.close(self._fd)
        self._fd = -1
        self.path.unlink(missing_ok=True)


@dataclass(frozen=True)
class TailSeries:
    """The rows a tail holds of one series, oldest first."""

    paths: list[str]
    t_ns: np.ndarray
    values: np.ndarray  # one row per instant, one column per path


def tail_rows(path: Path) -> tuple[str, list[TailSeries]]:
    """The recording id and the rows of the tail at ``path``; :class:`ValueError` if it is
    not one."""
    data = path.read_bytes()
    try:
        header = json.loads(data[:HEADER_BYTES].rstrip(b"\0"))
    except ValueError:
        raise ValueError(f"{path}: not a trace tail (no header)") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"{path}: not a trace tail")
    series = []
    for entry in header["series"]:
        paths, capacity, offset = entry["paths"], entry["capacity"], entry["offset"]
        size = _region_bytes(capacity, len(paths))
        if offset + size > len(data):
            raise ValueError(f"{path}: cut short")
        region = TailRegion(memoryview(data)[offset : offset + size], capacity, len(paths))
        halves = sorted(range(2), key=lambda h: int(region.batch[h]))
        t = [region.t[h, : _rows(region, h, capacity)] for h in halves]
        v = [region.values[h, : _rows(region, h, capacity)] for h in halves]
        series.append(TailSeries(list(paths), np.concatenate(t), np.concatenate(v)))
    return str(header["recording_id"]), series


def _rows(region: TailRegion, half: int, capacity: int) -> int:
    return int(min(max(region.rows[half], 0), capacity))
