"""Traces to Rerun ``.rrd`` files, batched: rows are buffered and sent with ``send_columns``.

One ``rr.log`` call costs tens of microseconds, too much at 1 kHz; a column batch costs
about half a microsecond a sample.  Every process of a run writes its own file with the
same ``recording_id``, so the viewer merges them.  Times are integer nanoseconds on the
``sim_time`` timeline (the run's clock from its epoch).  Events are text logs.  Nothing
here spawns or serves a viewer; :meth:`TraceSink.close` flushes so the file is complete.
A long-running service can rotate its files and keep only the newest.

Traces never stop control and never destroy evidence: rows are written within
``flush_interval_s`` and wait for it in the trace's tail file, which a SIGKILL does not
take (:mod:`rigkit.trace_tail`; ``stickslip repair`` puts them back); a file
that cannot be created at start for want of space, or a disk that fills, degrades to
counted, logged dropped rows (the service runs on, and retries every ``RETRY_S``);
rotation follows monotonic time (a wall-clock step neither stops nor speeds it) and never
overwrites a file; retention keeps the files of the last ``keep_starts`` starts and any
file younger than ``keep_min_age_hours``, whatever ``keep_files`` says.
"""

from __future__ import annotations

import logging
import os
import queue
import re
import shutil
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from rigkit.settings import Settings, require, setting, unwritable
from rigkit.trace_layout import BLUEPRINT, ENTITIES, series_label
from rigkit.trace_tail import TailRegion, TraceTail, tail_path

log = logging.getLogger(__name__)
TIMELINE = "sim_time"
MAX_FLUSH_ROWS = 100_000  # rows held in memory between two writes
APPLICATION_ID = "stickslip"


def in_state_directory(path: str) -> str:
    """A relative output path under ``$STATE_DIRECTORY`` when systemd gives one (its unit's
    ``StateDirectory=``, /var/lib/stickslip), else as it is (the working directory): one
    config serves the rig and a checkout."""
    state = os.environ.get("STATE_DIRECTORY", "").split(":")[0]
    if not path or not state or Path(path).is_absolute():
        return path
    return str(Path(state) / path)


@dataclass(frozen=True)
class TraceSettings(Settings):
    SECTION = "trace"

    rrd_path: str = setting(
        "controller.rrd", help="the Rerun file (relative: in the service's state folder)"
    )
    recording_id: str = setting("stickslip", help="processes that share it merge in the viewer")
    stats_path: str = setting("", help="JSON of the exit statistics; empty: none")
    flush_rows: int = setting(
        2000, ge=1, le=MAX_FLUSH_ROWS, help="rows held in memory between two writes"
    )
    # a footer indexes every chunk and the sink holds that index in memory until the file
    # closes (about 6 MiB an hour at 1 kHz): bounded by rotate_minutes on a long-lived service
    write_footer: bool = setting(True, help="index the file at its end (rrd verify needs it)")
    rotate_minutes: float = setting(
        0.0, unit="min", ge=0.0, le=525_600.0, help="> 0: a new file this often ({start})"
    )
    keep_files: int = setting(
        0, ge=0, le=100_000, help="> 0: the newest files of rrd_path's pattern kept"
    )
    keep_starts: int = setting(
        5, ge=0, le=10_000, help="the files of the last this many starts are never deleted"
    )
    keep_min_age_hours: float = setting(
        24.0, unit="h", ge=0.0, le=87_600.0, help="nor any file younger than this"
    )
    flush_interval_s: float = setting(
        0.5, unit="s", ge=0.01, le=60.0, help="rows reach the file at least this often"
    )
    epoch_ns: int = setting(
        -1, unit="ns", ge=-1, le=10**18, help="trace time zero; < 0: the process start"
    )

    def output_paths(self) -> dict[str, str]:
        """The files the service writes, by key: their folders must exist and be writable."""
        return {
            "trace.stats_path": self.stats_path,
            "trace.rrd_path": self.rrd_path.replace("{start}", "start"),
        }

    PATH_FIELDS: ClassVar[tuple[str, ...]] = ("rrd_path", "stats_path")

    def validate(self) -> None:
        for name in self.PATH_FIELDS:  # a relative path lives in the service's state folder
            object.__setattr__(self, name, in_state_directory(getattr(self, name)))
        require(
            self.rotate_minutes == 0.0 or self.rotate_minutes >= 1.0,
            f"trace.rotate_minutes: 0 (never) or >= 1, got {self.rotate_minutes!r}",
        )
        if self.rotate_minutes or self.keep_files:
            require(
                "{start}" in self.rrd_path,
                "trace.rrd_path: must contain {start} when trace.rotate_minutes or "
                f"trace.keep_files is set, got {self.rrd_path!r}",
            )


class SeriesBuffer:
    """Rows of scalars for a set of entity paths, sent every ``capacity`` rows; held in the
    sink's tail file while they wait (:mod:`rigkit.trace_tail`), when it has one."""

    def __init__(
        self,
        sink: TraceSink,
        paths: Sequence[str],
        capacity: int,
        tail: TailRegion | None = None,
    ):
        self.sink = sink
        self.paths = list(paths)
        self.capacity = capacity
        self.tail = tail
        self._half = 0
        self.batches = 0
        if tail is None:
            self.t = np.zeros(capacity, dtype=np.int64)
            self.values = np.zeros((capacity, len(self.paths)))
        else:
            self.t, self.values = tail.t[0], tail.values[0]
            tail.batch[0] = 1  # the batch being filled is the newest
        self.rows = 0
        self.sent = 0
        self.interval_ns = int(sink.flush_interval_s * 1e9)
        self._first_ns = 0  # monotonic: when the oldest buffered row came

    def append(self, t_ns: int, values: Sequence[float]) -> None:
        """One row; sent when the buffer is full or its oldest row waited the interval."""
        self.t[self.rows] = t_ns
        self.values[self.rows] = values
        self.rows += 1
        if self.tail is not None:
            self.tail.rows[self._half] = self.rows
        now = time.monotonic_ns()
        if self.rows == 1:
            self._first_ns = now
        if self.rows == self.capacity or now - self._first_ns >= self.interval_ns:
            self.flush()

    def append_block(self, t_ns: np.ndarray, values: np.ndarray) -> None:
        """Rows at once (``values`` one row per instant): as many :meth:`append` calls."""
        start = 0
        while start < t_ns.shape[0]:
            take = min(self.capacity - self.rows, t_ns.shape[0] - start)
            self.t[self.rows : self.rows + take] = t_ns[start : start + take]
            self.values[self.rows : self.rows + take] = values[start : start + take]
            if self.rows == 0:
                self._first_ns = time.monotonic_ns()
            self.rows += take
            if self.tail is not None:
                self.tail.rows[self._half] = self.rows
            start += take
            now = time.monotonic_ns()
            if self.rows == self.capacity or now - self._first_ns >= self.interval_ns:
                self.flush()

    def flush(self) -> None:
        if self.rows == 0:
            return
        self.sink.send_block(
            self.paths, self.t[: self.rows].copy(), self.values[: self.rows].copy()
        )
        self.sent += self.rows
        self.rows = 0
        self.batches += 1
        if self.tail is not None:  # this batch stays in its half until the next is sent
            self._half ^= 1
            self.tail.rows[self._half] = 0
            self.tail.batch[self._half] = self.batches + 1
            self.t, self.values = self.tail.t[self._half], self.tail.values[self._half]


class TraceFileError(RuntimeError):
    """The trace file cannot be opened (the message names ``trace.rrd_path``)."""


def require_writable(key: str, path: str) -> None:
    """An output file's folder must exist and be writable, checked before the service
    starts (so that it cannot run for hours and then lose what it was to write)."""
    reason = unwritable(Path(path)) if path else None
    if reason is not None:
        raise TraceFileError(f"{key}: cannot write {path}: {reason}")


def _no_space(text: str) -> bool:
    return "No space left" in text or "os error 28" in text or "Errno 28" in text


def _unused(path: str) -> str:
    """``path``, or with ``-1``, ``-2``, ... before its suffix if that name is taken."""
    candidate, n = Path(path), 0
    while candidate.exists():
        n += 1
        candidate = Path(path).with_name(f"{Path(path).stem}-{n}{Path(path).suffix}")
    return str(candidate)


class TraceSink:
    """A Rerun recording streamed to ``path`` (empty path: tracing off).

    ``{start}`` in the path becomes the UTC time the file was opened (with ``-1``, ``-2``
    added should that name exist: nothing is overwritten).  With ``rotate_s`` the sink
    opens a new file that often on the monotonic clock, between two column batches, so
    that every batch lies whole in one file; with ``keep_files`` it then deletes the oldest
    files of the path's pattern beyond that many, except those of the last
    ``keep_starts`` starts (a ledger beside the files records which start wrote which)
    and those younger than ``keep_min_age_s``.  The blueprint goes to the first file
    only: the SDK keeps every blueprint it builds, so re-sending one per file would grow
    without end; later files open with the viewer's default layout.
    """

    RETRY_S = 30.0  # a file that could not be opened for want of space is tried again

    def __init__(
        self,
        path: str,
        recording_id: str,
        flush_rows: int = 2000,
        write_footer: bool = False,
        rotate_s: float = 0.0,
        keep_files: int = 0,
        wall_clock: Callable[[], float] = time.time,
        monotonic: Callable[[], float] = time.monotonic,
        flush_interval_s: float = 0.5,
        keep_starts: int = 5,
        keep_min_age_s: float = 86_400.0,
        min_free_bytes: int = 16 * 1024 * 1024,
    ):
        self.pattern = path
        self.flush_rows = flush_rows
        self.flush_interval_s = flush_interval_s
        self.write_footer = write_footer
        self.rotate_s = rotate_s
        self.keep_files = keep_files
        self.keep_starts = keep_starts
        self.keep_min_age_s = keep_min_age_s
        self.min_free_bytes = min_free_bytes  # below this beside the file, rows are dropped
        self.wall_clock = wall_clock
        self.monotonic = monotonic
        self.start_id = f"{time.time_ns()}-{os.getpid()}"
        self.buffers: list[SeriesBuffer] = []
        self.files: list[str] = []
        self._rec: Any = None
        self._opened_at = 0.0
        self.events_logged = 0
        self.blocks_failed = 0
        self.rows_dropped = 0
        self.events_dropped = 0
        self.degraded = ""  # why rows are being dropped, when they are
        self._retry_at = 0.0
        self._blocks: queue.Queue[tuple[list[str], np.ndarray, np.ndarray] | None] = queue.Queue()
        self._sender: threading.Thread | None = None
        self._labels: dict[str, str] = {}
        self._tail: TraceTail | None = None
        self.recording_id = recording_id
        self.path = ""
        if path:
            os.environ.setdefault("RERUN_ANALYTICS", "0")
            # the SDK warns at every file opened without a footer, which is our choice
            os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")
            import rerun as rr

            self._rr = rr
            self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
            try:
                self._open_file()
            except TraceFileError as exc:
                if not _no_space(str(exc)):
                    raise
                self._degrade(f"{exc}; the service runs on, its rows dropped and counted")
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
            flush_interval_s=settings.flush_interval_s,
            keep_starts=settings.keep_starts,
            keep_min_age_s=settings.keep_min_age_hours * 3600.0,
        )

    def _degrade(self, reason: str) -> None:
        if not self.degraded:
            log.error("trace: %s", reason)
        self.degraded = reason
        self._retry_at = self.monotonic() + self.RETRY_S

    def _open_file(self) -> None:
        self._opened_at = self.monotonic()
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(self.wall_clock()))
        path = self.pattern.replace("{start}", stamp)
        if path == self.path:
            return
        path = _unused(path) if "{start}" in self.pattern else path
        try:
            self._rec.save(path, write_footer=self.write_footer)
        except (RuntimeError, OSError) as exc:
            raise TraceFileError(f"trace.rrd_path: cannot write {path}: {exc}") from None
        self.path = path
        self.files.append(path)
        self._follow_with_tail(path)
        if "{start}" in self.pattern:
            self._record_start(path)
        if self.keep_files:
            self._delete_old_files()

    def _follow_with_tail(self, path: str) -> None:
        """The tail file beside the trace's file: made with the first, renamed with the
        others (a rotation); a tail that cannot be made is a warning, not a stop."""
        try:
            if self._tail is None:
                self._tail = TraceTail(tail_path(path), self.recording_id)
            else:
                self._tail.move(tail_path(path))
        except OSError as exc:
            log.warning(
                "trace: no tail beside %s (%s): a crash loses up to %g s",
                path,
                exc,
                self.flush_interval_s,
            )

    def _ledger(self) -> Path:
        pattern = Path(self.pattern)
        return pattern.parent / f".{pattern.name.replace('{start}', '_')}.starts"

    def _record_start(self, path: str) -> None:
        try:
            with self._ledger().open("a") as ledger:
                ledger.write(f"{self.start_id} {Path(path).name}\n")
        except OSError as exc:
            log.warning("trace: cannot note %s in %s: %s", path, self._ledger(), exc)

    def _forget_start(self) -> None:
        """This start's lines out of the ledger (a start that left no file protects
        none); the ledger goes when none are left."""
        ledger = self._ledger()
        try:
            lines = ledger.read_text().splitlines(keepends=True)
            kept = [line for line in lines if not line.startswith(f"{self.start_id} ")]
            if kept:
                ledger.write_text("".join(kept))
            else:
                ledger.unlink()
        except OSError as exc:
            log.warning("trace: cannot update %s: %s", ledger, exc)

    def _protected(self, files: list[Path]) -> set[str]:
        """Names of files no retention deletes: the last starts' and the young ones."""
        try:
            lines = self._ledger().read_text().split()
        except OSError:
            lines = []
        pairs = list(zip(lines[0::2], lines[1::2], strict=False))
        starts: list[str] = []
        for start, _ in pairs:
            if start not in starts:
                starts.append(start)
        recent = set(starts[-self.keep_starts :]) if self.keep_starts else set()
        keep = {name for start, name in pairs if start in recent}
        now = self.wall_clock()
        for f in files:
            try:
                if now - f.stat().st_mtime < self.keep_min_age_s:
                    keep.add(f.name)
            except OSError:
                continue
        keep.add(Path(self.path).name)
        return keep

    def _delete_old_files(self) -> None:
        pattern = Path(self.pattern)
        head, _, tail = pattern.name.partition("{start}")
        name = re.compile(re.escape(head) + r"\d{8}T\d{6}Z(-\d+)?" + re.escape(tail) + "$")
        files = sorted(f for f in pattern.parent.iterdir() if name.match(f.name))
        keep = self._protected(files)
        excess = len(files) - self.keep_files
        for old in files:
            if excess <= 0:
                break
            if old.name in keep:
                continue
            try:
                old.unlink()
                excess -= 1
            except OSError as exc:
                log.warning("cannot delete old trace %s: %s", old, exc)

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {"files": list(self.files), "blocks_failed": self.blocks_failed}
        if self.rows_dropped or self.events_dropped or self.degraded:
            out.update(
                rows_dropped=self.rows_dropped,
                events_dropped=self.events_dropped,
                degraded=self.degraded,
            )
        return out

    @property
    def enabled(self) -> bool:
        return self._rec is not None

    def series(self, paths: Sequence[str]) -> SeriesBuffer:
        """A buffer of rows for ``paths``; each known path is named with its unit once."""
        region = None
        if self._tail is not None:
            try:
                region = self._tail.region(paths, self.flush_rows)
            except OSError as exc:
                log.warning("trace: %s: no tail for %s (%s)", self._tail.path, paths[0], exc)
        buffer = SeriesBuffer(self, paths, self.flush_rows, region)
        self.buffers.append(buffer)
        if self._rec is not None:
            for path in paths:
                if path in ENTITIES:
                    self._labels[path] = series_label(path)
                    self._rec.log(path, self._rr.SeriesLines(names=self._labels[path]), static=True)
        return buffer

    def send_block(self, paths: Sequence[str], t_ns: np.ndarray, values: np.ndarray) -> None:
        if self._rec is not None:
            self._blocks.put((list(paths), t_ns, values))

    def _send_blocks(self) -> None:
        rr = self._rr
        while (block := self._blocks.get()) is not None:
            try:
                if not self._writable():
                    self.rows_dropped += len(block[1])
                    continue
                if self.rotate_s and self.monotonic() - self._opened_at >= self.rotate_s:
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

    def _writable(self) -> bool:
        """Whether a block may go to the file now: one is open and its disk has room."""
        if not self.path:  # no file could be opened at start: try again now and then
            if self.monotonic() < self._retry_at:
                return False
            try:
                self._open_file()
            except TraceFileError as exc:
                self._degrade(str(exc))
                return False
            log.warning("trace: writing %s again, %d rows dropped", self.path, self.rows_dropped)
            self.degraded = ""
            return True
        try:
            free = shutil.disk_usage(Path(self.path).parent).free
        except OSError:
            return True
        if free < self.min_free_bytes:
            self._degrade(f"{free} bytes left beside {self.path}; rows dropped until there is room")
            return False
        if self.degraded:
            log.warning("trace: room again, %d rows were dropped", self.rows_dropped)
            self.degraded = ""
        return True

    def _rotate(self) -> None:
        try:
            self._open_file()
        except TraceFileError as exc:
            log.error("%s; still writing %s, next try in %g s", exc, self.path, self.rotate_s)
            return
        # the series keep their names in every file; the blueprint goes to the first only:
        # the SDK keeps every blueprint stream it sends (0.75 MiB a rotation, measured)
        for path, label in self._labels.items():
            self._rec.log(path, self._rr.SeriesLines(names=label), static=True)

    def event(self, t_ns: int, text: str, level: str = "INFO", path: str = "events") -> None:
        self.events_logged += 1
        if self._rec is None:
            return
        if not self.path or self.degraded:
            self.events_dropped += 1  # the service log has it
            return
        rr = self._rr
        self._rec.set_time(TIMELINE, duration=np.timedelta64(int(t_ns), "ns"))
        self._rec.log(path, rr.TextLog(text, level=level))

    def blueprint(self, views: Sequence[tuple[str, Sequence[str]]] = BLUEPRINT) -> None:
        """Time-series views, one per (title, entity paths), stacked vertically (default:
        the run's, :data:`rigkit.trace_layout.BLUEPRINT`)."""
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

    def discard(self) -> None:
        """Delete the files this sink wrote (after :meth:`close`): a service that never
        started leaves nothing behind."""
        for path in self.files:
            for name in (Path(path), tail_path(path)):
                try:
                    name.unlink(missing_ok=True)
                except OSError as exc:
                    log.warning("trace: cannot delete %s: %s", name, exc)
        if "{start}" in self.pattern:
            self._forget_start()
        self.files.clear()

    def close(self) -> None:
        whole = False
        try:
            self.flush()
            whole = True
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
            if self._tail is not None and whole:  # else it holds what the file may not
                self._tail.close()
                self._tail = None


def open_trace(settings: TraceSettings, session: Any) -> TraceSink:
    """A service's sink, opened after its Zenoh ``session`` so that a bad link config leaves
    no file behind; if the file cannot be opened, the session is closed before the
    :class:`TraceFileError` (a config error) propagates."""
    try:
        return TraceSink.from_settings(settings)
    except BaseException:
        session.close()
        raise
