"""Traces to Rerun ``.rrd`` files, batched: rows are buffered and sent with ``send_columns``.

One ``rr.log`` call costs tens of microseconds, too much at 1 kHz; a column batch costs
about half a microsecond a sample.  Every process of a run writes its own file with the
same ``recording_id``, so the viewer merges them.  Times are integer nanoseconds on the
``sim_time`` timeline (the run's clock from its epoch).  Events are text logs.  Nothing
here spawns or serves a viewer; :meth:`TraceSink.close` flushes so the file is complete.
A long-running service can rotate its files and keep only the newest.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller.settings import require, require_in, require_int_in

log = logging.getLogger(__name__)
TIMELINE = "sim_time"
MAX_FLUSH_ROWS = 100_000  # rows held in memory between two writes
APPLICATION_ID = "stickslip"


@dataclass(frozen=True)
class TraceSettings:
    rrd_path: str = "controller.rrd"
    recording_id: str = "stickslip"
    stats_path: str = ""
    flush_rows: int = 2000
    # a footer indexes every chunk and the sink holds that index in memory until it closes
    write_footer: bool = False
    rotate_minutes: float = 0.0  # > 0: a new file this often ({start} names each one)
    keep_files: int = 0  # > 0: the newest files of rrd_path's pattern kept, older deleted
    epoch_ns: int = -1  # < 0: the process start; the harness sets one for every process

    def output_paths(self) -> dict[str, str]:
        """The files the service writes besides the trace, by key."""
        return {"trace.stats_path": self.stats_path}

    def __post_init__(self) -> None:
        require_int_in("trace.flush_rows", self.flush_rows, 1, MAX_FLUSH_ROWS)
        require_int_in("trace.keep_files", self.keep_files, 0, 100_000)
        require_in("trace.rotate_minutes", self.rotate_minutes, 0.0, 525_600.0)  # a year
        require_int_in("trace.epoch_ns", self.epoch_ns, -1, 10**18)  # 31 years of uptime
        require(
            self.rotate_minutes == 0.0 or self.rotate_minutes >= 1.0,
            f"trace.rotate_minutes: 0 (never) or >= 1, got {self.rotate_minutes!r}",
        )
        require(self.keep_files >= 0, "trace.keep_files: must be >= 0 (0 keeps every file)")
        if self.rotate_minutes or self.keep_files:
            require(
                "{start}" in self.rrd_path,
                "trace.rrd_path: must contain {start} when trace.rotate_minutes or "
                f"trace.keep_files is set, got {self.rrd_path!r}",
            )


class SeriesBuffer:
    """Rows of scalars for a set of entity paths, sent every ``capacity`` rows."""

    def __init__(self, sink: TraceSink, paths: Sequence[str], capacity: int):
        self.sink = sink
        self.paths = list(paths)
        self.capacity = capacity
        self.t = np.zeros(capacity, dtype=np.int64)
        self.values = np.zeros((capacity, len(self.paths)))
        self.rows = 0
        self.sent = 0

    def append(self, t_ns: int, values: Sequence[float]) -> None:
        self.t[self.rows] = t_ns
        self.values[self.rows] = values
        self.rows += 1
        if self.rows == self.capacity:
            self.flush()

    def flush(self) -> None:
        if self.rows == 0:
            return
        self.sink.send_block(
            self.paths, self.t[: self.rows].copy(), self.values[: self.rows].copy()
        )
        self.sent += self.rows
        self.rows = 0


class TraceFileError(RuntimeError):
    """The trace file cannot be opened (the message names ``trace.rrd_path``)."""


def require_writable(key: str, path: str) -> None:
    """An output file's folder must exist and be writable, checked before the service
    starts (so that it cannot run for hours and then lose what it was to write)."""
    if not path:
        return
    target = Path(path)
    folder = target.parent
    if not folder.is_dir():
        raise TraceFileError(f"{key}: cannot write {path}: no such folder")
    if target.is_dir() or not os.access(folder, os.W_OK):
        raise TraceFileError(f"{key}: cannot write {path}: not writable")
    if target.exists() and not os.access(target, os.W_OK):
        raise TraceFileError(f"{key}: cannot write {path}: not writable")


class TraceSink:
    """A Rerun recording streamed to ``path`` (empty path: tracing off).

    ``{start}`` in the path becomes the UTC time the file was opened.  With ``rotate_s``
    the sink opens a new file that often, between two column batches, so that every batch
    lies whole in one file; with ``keep_files`` it then deletes the oldest files that
    match the path's pattern beyond that many.  The blueprint goes to the first file only:
    the SDK keeps every blueprint it builds, so re-sending one per file would grow without
    end; later files open with the viewer's default layout.
    """

    def __init__(
        self,
        path: str,
        recording_id: str,
        flush_rows: int = 2000,
        write_footer: bool = False,
        rotate_s: float = 0.0,
        keep_files: int = 0,
        wall_clock: Callable[[], float] = time.time,
    ):
        self.pattern = path
        self.flush_rows = flush_rows
        self.write_footer = write_footer
        self.rotate_s = rotate_s
        self.keep_files = keep_files
        self.wall_clock = wall_clock
        self.buffers: list[SeriesBuffer] = []
        self.files: list[str] = []
        self._rec: Any = None
        self._opened_at = 0.0
        self.events_logged = 0
        self.blocks_failed = 0
        self._blocks: queue.Queue[tuple[list[str], np.ndarray, np.ndarray] | None] = queue.Queue()
        self._sender: threading.Thread | None = None
        self.path = ""
        if path:
            os.environ.setdefault("RERUN_ANALYTICS", "0")
            # the SDK warns at every file opened without a footer, which is our choice
            os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")
            import rerun as rr

            self._rr = rr
            self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
            self._open_file()
            # column batches are built and sent off the control loop's thread
            self._sender = threading.Thread(
                target=self._send_blocks, name="rerun-sender", daemon=True
            )
            self._sender.start()

    @classmethod
    def from_settings(cls, settings: TraceSettings) -> TraceSink:
        return cls(
            settings.rrd_path,
            settings.recording_id,
            settings.flush_rows,
            settings.write_footer,
            settings.rotate_minutes * 60.0,
            settings.keep_files,
        )

    def _open_file(self) -> None:
        self._opened_at = self.wall_clock()
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(self._opened_at))
        path = self.pattern.replace("{start}", stamp)
        if path == self.path:
            return
        try:
            self._rec.save(path, write_footer=self.write_footer)
        except (RuntimeError, OSError) as exc:
            raise TraceFileError(f"trace.rrd_path: cannot write {path}: {exc}") from None
        self.path = path
        self.files.append(path)
        if self.keep_files:
            self._delete_old_files()

    def _delete_old_files(self) -> None:
        stamp_glob = "[0-9]" * 8 + "T" + "[0-9]" * 6 + "Z"
        pattern = Path(self.pattern.replace("{start}", stamp_glob))
        files = sorted(pattern.parent.glob(pattern.name))
        for old in files[: max(0, len(files) - self.keep_files)]:
            if str(old) != self.path:
                try:
                    old.unlink()
                except OSError as exc:
                    log.warning("cannot delete old trace %s: %s", old, exc)

    def stats(self) -> dict[str, Any]:
        return {"files": list(self.files), "blocks_failed": self.blocks_failed}

    @property
    def enabled(self) -> bool:
        return self._rec is not None

    def series(self, paths: Sequence[str]) -> SeriesBuffer:
        buffer = SeriesBuffer(self, paths, self.flush_rows)
        self.buffers.append(buffer)
        return buffer

    def send_block(self, paths: Sequence[str], t_ns: np.ndarray, values: np.ndarray) -> None:
        if self._rec is not None:
            self._blocks.put((list(paths), t_ns, values))

    def _send_blocks(self) -> None:
        rr = self._rr
        while (block := self._blocks.get()) is not None:
            try:
                if self.rotate_s and self.wall_clock() - self._opened_at >= self.rotate_s:
                    self._rotate()
                paths, t_ns, values = block
                times = rr.TimeColumn(TIMELINE, duration=t_ns.astype("timedelta64[ns]"))
                for j, path in enumerate(paths):
                    self._rec.send_columns(
                        path, indexes=[times], columns=rr.Scalars.columns(scalars=values[:, j])
                    )
            except Exception:
                self.blocks_failed += 1
                log.exception("trace block of %d rows not written", len(block[1]))
            finally:
                self._blocks.task_done()

    def _rotate(self) -> None:
        try:
            self._open_file()
        except TraceFileError as exc:
            log.error("%s; still writing %s, next try in %g s", exc, self.path, self.rotate_s)

    def event(self, t_ns: int, text: str, level: str = "INFO", path: str = "events") -> None:
        self.events_logged += 1
        if self._rec is None:
            return
        rr = self._rr
        self._rec.set_time(TIMELINE, duration=np.timedelta64(int(t_ns), "ns"))
        self._rec.log(path, rr.TextLog(text, level=level))

    def blueprint(self, views: Sequence[tuple[str, Sequence[str]]]) -> None:
        """Time-series views, one per (title, entity paths), stacked vertically."""
        if self._rec is None:
            return
        import rerun.blueprint as rrb

        panels = [rrb.TimeSeriesView(name=title, contents=list(paths)) for title, paths in views]
        self._rec.send_blueprint(rrb.Blueprint(rrb.Vertical(*panels), collapse_panels=True))

    def flush(self) -> None:
        """Send every buffered row and wait until the file has it."""
        for buffer in self.buffers:
            buffer.flush()
        if self._rec is not None:
            self._blocks.join()
            self._rec.flush()

    def close(self) -> None:
        try:
            self.flush()
        finally:
            if self._sender is not None:
                self._blocks.put(None)
                self._sender.join(timeout=10.0)
                self._sender = None
            if self._rec is not None:
                try:
                    self._rec.disconnect()
                except Exception:
                    log.debug("rerun disconnect failed", exc_info=True)
                self._rec = None


def open_trace(settings: TraceSettings, session: Any) -> TraceSink:
    """A service's sink, opened after its Zenoh ``session`` so that a bad link config leaves
    no file behind; if the file cannot be opened, the session is closed before the
    :class:`TraceFileError` (a config error) propagates."""
    try:
        return TraceSink.from_settings(settings)
    except BaseException:
        session.close()
        raise
