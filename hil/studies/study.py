"""Run a study's cells (many offline runs, one metrics row each) on a local process pool
or a Dask distributed cluster, resumably.

A study lives in one directory: ``study.json`` (what it is: kind, spec and the product's
version) and ``cells.jsonl`` (one finished cell a line, appended as batches finish).  Run
again with the same spec, only the missing cells run; a directory holding another spec,
another kind or another version's study is refused before anything is written.  Cells
are deterministic: each carries everything its run needs (seed included), so the pool,
the cluster and a resumed study give the same row for the same cell.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigkit.version import product_version
from rigkit.well import Well

BATCH_CELLS = 25  # cells a worker runs per task: a law compiles once per worker process
SCHEDULER_TIMEOUT_S = 5.0

CellRunner = Callable[[Well, dict[str, Any]], dict[str, Any]]


class StudyError(ValueError):
    """A study directory or scheduler that cannot be used (bad input: exit 2)."""


@dataclass(frozen=True)
class StudyStore:
    """A study's directory: its identity and the cells finished so far."""

    folder: Path
    kind: str
    spec: dict[str, Any]

    @property
    def identity(self) -> dict[str, Any]:
        return {"kind": self.kind, "version": product_version(), "spec": self.spec}

    def open(self) -> dict[int, dict[str, Any]]:
        """Claim the folder (or check it holds this very study) and return its finished
        cells by index.  Refuses, writing nothing, a folder of another study."""
        manifest = self.folder / "study.json"
        if manifest.exists():
            try:
                found = json.loads(manifest.read_text())
            except (OSError, ValueError) as exc:
                raise StudyError(f"{manifest}: not a study manifest ({exc})") from None
            mine = json.loads(json.dumps(self.identity))
            differs = first_difference(found, mine, ("kind", "version", "spec"))
            if differs is not None:
                key, here, asked = differs
                raise StudyError(
                    f"{self.folder} holds another study (its {key} differs: "
                    f"{_short(here)} here, {_short(asked)} asked); "
                    "nothing was overwritten: choose another --out"
                )
            return dict(self._finished())
        if self.folder.exists() and any(self.folder.iterdir()):
            raise StudyError(
                f"{self.folder} is not empty and holds no study.json; nothing was "
                "overwritten: choose another --out"
            )
        self.folder.mkdir(parents=True, exist_ok=True)
        manifest.write_text(json.dumps(self.identity, indent=2, allow_nan=False) + "\n")
        return {}

    def _finished(self) -> Iterator[tuple[int, dict[str, Any]]]:
        path = self.folder / "cells.jsonl"
        if not path.exists():
            return
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except ValueError:
                continue  # a line torn by a crash: that cell runs again
            yield int(row.pop("index")), row

    def append(self, rows: Sequence[tuple[int, dict[str, Any]]]) -> None:
        with (self.folder / "cells.jsonl").open("a") as out:
            for index, row in rows:
                out.write(json.dumps({"index": index, **row}, allow_nan=False) + "\n")
            out.flush()
            os.fsync(out.fileno())


_ABSENT = "(absent)"


def first_difference(
    here: Any, asked: Any, keys: Sequence[str] | None = None, path: str = ""
) -> tuple[str, Any, Any] | None:
    """The first field (its dotted path, ``axes.wob``; a list's item as ``[i]``) whose
    value differs between two JSON values, with both values; None if they are equal.
    ``keys`` orders a mapping's fields (its own order else, then the other's extra)."""
    if isinstance(here, dict) and isinstance(asked, dict):
        order = list(keys) if keys is not None else list(here)
        order += [k for k in asked if k not in order]
        for key in order:
            inner = f"{path}.{key}" if path else key
            if key not in here or key not in asked:
                return inner, here.get(key, _ABSENT), asked.get(key, _ABSENT)
            found = first_difference(here[key], asked[key], path=inner)
            if found is not None:
                return found
        return None
    if isinstance(here, list) and isinstance(asked, list) and len(here) == len(asked):
        for i, (a, b) in enumerate(zip(here, asked, strict=True)):
            found = first_difference(a, b, path=f"{path}[{i}]")
            if found is not None:
                return found
        return None
    return None if here == asked else (path, here, asked)


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def _run_batch(
    runner: CellRunner, well: Well, batch: list[tuple[int, dict[str, Any]]]
) -> list[tuple[int, dict[str, Any]]]:
    return [(index, runner(well, cell)) for index, cell in batch]


def run_study(
    store: StudyStore,
    cells: Sequence[dict[str, Any]],
    runner: CellRunner,
    well: Well,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every cell's row, in the cells' order: those ``store`` has, and the rest run on
    ``workers`` local processes (default one per core) or on the Dask cluster whose
    scheduler is at ``scheduler``.  Rows are stored as their batch finishes."""
    client = _connect(scheduler) if scheduler else None
    try:
        done = store.open()
        todo = [(i, cell) for i, cell in enumerate(cells) if i not in done]
        batches = [todo[k : k + BATCH_CELLS] for k in range(0, len(todo), BATCH_CELLS)]
        bar = _progress_bar(len(cells), len(done), progress)
        try:
            for rows in _batches_run(batches, runner, well, workers, client):
                store.append(rows)
                done.update(rows)
                bar.update(len(rows))
        finally:
            bar.close()
    finally:
        if client is not None:
            client.close()
    return [done[i] for i in range(len(cells))]


def _batches_run(
    batches: list[list[tuple[int, dict[str, Any]]]],
    runner: CellRunner,
    well: Well,
    workers: int | None,
    client: Any,
) -> Iterator[list[tuple[int, dict[str, Any]]]]:
    if not batches:
        return
    if client is not None:
        from distributed import as_completed as dask_completed

        futures = client.map(
            _run_batch, [runner] * len(batches), [well] * len(batches), batches, pure=False
        )
        with client.as_current():
            for future in dask_completed(futures):
                yield future.result()
        return
    workers = workers or min(len(batches), os.cpu_count() or 1)
    if workers <= 1:
        for batch in batches:
            yield _run_batch(runner, well, batch)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_run_batch, runner, well, batch) for batch in batches]
        for future in as_completed(futures):
            yield future.result()


def _connect(address: str) -> Any:
    from distributed import Client

    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise StudyError(f"--scheduler {address}: unreachable ({exc})") from None


def _progress_bar(total: int, done: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=done,
        unit="cell",
        file=sys.stderr,
        disable=not enabled,
        mininterval=1.0,
        dynamic_ncols=True,
    )


def finite_or_none(value: Any) -> Any:
    """A metric for JSON: floats that are not finite become None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
