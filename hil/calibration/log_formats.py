"""Reading a drilling log's columns from the formats rigs and labs export.

CSV (and ``.csv.gz``), MATLAB ``.mat`` (:func:`scipy.io.loadmat`), LAS 2.0 well logs
(``lasio``), the project's own ``.rrd`` traces and python-can ASC/BLF logs decoded with the
MWD DBC.  A reader gives :class:`Series`: a table's columns (their time is a column of the
same table) or series with their own time stamps (``.rrd`` entities, CAN signals), each with
the unit its source declares, if any.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.calibration.channels import LogError, si_unit

CAN_SIGNALS = {  # DBC signal -> channel (rigkit/mwd.dbc)
    "BitSpeed": "bit_speed",
    "TorqueOnBit": "torque_on_bit",
    "WeightOnBit": "wob",
}
RRD_ENTITIES = {  # trace entity -> channel (rigkit/trace_layout.py)
    "plant/bit_speed": "bit_speed",
    "plant/surface_speed": "surface_speed",
    "plant/surface_torque": "surface_torque",
    "plant/torque_on_bit": "torque_on_bit",
}


@dataclass(frozen=True)
class Series:
    """One column of a log: its values, its own time stamps [s] (None: a table's column,
    timed by the table's time column) and the unit its source gives (None: unsaid)."""

    name: str
    values: np.ndarray
    unit: str | None = None
    t: np.ndarray | None = None


def _numeric(name: str, values: object) -> np.ndarray | None:
    array = np.asarray(values)
    if array.dtype.kind not in "fiu":
        return None
    return array.astype(float).ravel()


def read_csv(path: Path) -> list[Series]:
    import pandas as pd

    try:
        frame = pd.read_csv(path, comment="#", skipinitialspace=True)
    except (ValueError, UnicodeDecodeError) as exc:
        raise LogError(f"{path}: not a readable CSV: {exc}") from None
    out = []
    for name in frame.columns:
        values = pd.to_numeric(frame[name], errors="coerce").to_numpy(dtype=float)
        out.append(Series(str(name), values))
    return out


def read_mat(path: Path) -> list[Series]:
    from scipy.io import loadmat

    try:
        data = loadmat(path, squeeze_me=True)
    except (ValueError, NotImplementedError, OSError) as exc:
        raise LogError(f"{path}: not a readable MATLAB file: {exc}") from None
    out = []
    for name, value in data.items():
        if name.startswith("__"):
            continue
        values = _numeric(name, value)
        if values is not None and values.size > 1:
            out.append(Series(name, values))
    return out


def read_las(path: Path) -> list[Series]:
    import lasio

    try:
        las = lasio.read(str(path))
    except Exception as exc:  # lasio raises its own, and ValueError, KeyError, ...
        raise LogError(f"{path}: not a readable LAS file: {exc}") from None
    return [
        Series(curve.mnemonic, np.asarray(curve.data, dtype=float), curve.unit or None)
        for curve in las.curves
    ]


def read_rrd(path: Path) -> list[Series]:
    from hil.review.rrd import read_rrd as read_trace

    contents = read_trace(path)
    out = []
    for entity, (t_ns, values) in contents.series.items():
        channel = RRD_ENTITIES.get(entity)
        name = channel if channel is not None else entity
        unit = si_unit(channel) if channel is not None else None
        out.append(Series(name, np.asarray(values, dtype=float), unit, t_ns * 1e-9))
    return out


def read_can(path: Path) -> list[Series]:
    import can
    import cantools

    from rigkit.wire import mwd_database

    database = mwd_database()
    samples: dict[str, tuple[list[float], list[float]]] = {}
    try:
        with can.LogReader(str(path)) as reader:
            for message in reader:
                try:
                    frame = database.get_message_by_frame_id(message.arbitration_id)
                    decoded = frame.decode(message.data)
                except (KeyError, ValueError, cantools.database.DecodeError):
                    continue  # another frame on the bus, or a malformed one
                if decoded.get("Status", 0) != 0:
                    continue  # the tool marks the sample faulty
                for signal, channel in CAN_SIGNALS.items():
                    if signal in decoded:
                        times, values = samples.setdefault(channel, ([], []))
                        times.append(float(message.timestamp))
                        values.append(float(decoded[signal]))
    except (OSError, ValueError) as exc:
        raise LogError(f"{path}: not a readable CAN log: {exc}") from None
    return [
        Series(channel, np.asarray(values), si_unit(channel), np.asarray(times))
        for channel, (times, values) in samples.items()
    ]


READERS: dict[str, Callable[[Path], list[Series]]] = {
    ".csv": read_csv,
    ".gz": read_csv,
    ".mat": read_mat,
    ".las": read_las,
    ".rrd": read_rrd,
    ".asc": read_can,
    ".blf": read_can,
}


def read_series(path: Path) -> list[Series]:
    """Every numeric column of the log at ``path``, by its suffix."""
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        known = ", ".join(sorted(READERS))
        raise LogError(f"{path}: unknown log format {path.suffix!r} (one of {known})")
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    return reader(path)
