"""One run's ``.rrd`` files as one table, through Rerun's own dataframe API.

Both processes of a run write under one recording id, so the viewer opens them as one
recording.  In a catalog dataset that id is one segment; each file is registered as a
layer of its own (named after the file, ``controller`` and ``plant``), so no file's
columns hide another's.  Needs ``rerun-sdk[catalog]`` (datafusion and pandas).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hil.review.report import rrd_files
from rigkit.telemetry import TIMELINE


def run_table(targets: Sequence[str | Path] | str | Path, contents: Sequence[str] = ()) -> Any:
    """A pandas DataFrame of the run: one row per ``sim_time`` instant, one column per
    component (``/plant/bit_speed:Scalars:scalars``, ...), ``contents`` limiting the
    entities (e.g. ``["/plant/**"]``; default all).  ``targets``: a run directory or files."""
    import rerun as rr

    items = [targets] if isinstance(targets, str | Path) else list(targets)
    files = [f for item in items for f in rrd_files(Path(item))]
    with rr.server.Server() as server:
        dataset = server.client().create_dataset("run")
        dataset.register([f.resolve().as_uri() for f in files], layer_name=[f.stem for f in files])
        reader = dataset.filter_contents(list(contents)) if contents else dataset
        return reader.reader(index=TIMELINE).to_pandas()
