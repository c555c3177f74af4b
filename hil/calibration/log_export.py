"""Writing a drilling log (channels in SI, ``time`` among them) in the formats
:mod:`hil.calibration.log_formats` reads: CSV, MATLAB ``.mat``, LAS 2.0, ``.rrd`` (the trace's
``plant/*`` entities) and CAN ASC/BLF (the MWD DBC's frames: bit speed, torque and WOB)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil.calibration.channels import CHANNELS
from hil.calibration.log_formats import RRD_ENTITIES

CSV_NAMES = {
    "time": "t_s",
    "bit_speed": "bit_speed_rad_s",
    "surface_speed": "surface_speed_rad_s",
    "surface_torque": "surface_torque_n_m",
    "torque_on_bit": "torque_on_bit_n_m",
    "wob": "wob_n",
}
LAS_UNITS = {
    "time": "s",
    "bit_speed": "rad/s",
    "surface_speed": "rad/s",
    "surface_torque": "N.m",
    "torque_on_bit": "N.m",
    "wob": "N",
}


def _present(log: dict[str, np.ndarray]) -> list[str]:
    return [c for c in CHANNELS if c in log]


def write_csv(log: dict[str, np.ndarray], path: Path, digits: int = 9) -> None:
    """The log as the project's CSVs are written (units in the column names)."""
    names = _present(log)
    table = np.column_stack([log[c] for c in names])
    header = ",".join(CSV_NAMES[c] for c in names)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt=f"%.{digits}g")


def write_mat(log: dict[str, np.ndarray], path: Path) -> None:
    from scipy.io import savemat

    savemat(path, {CSV_NAMES[c]: log[c] for c in _present(log)})


def write_las(log: dict[str, np.ndarray], path: Path) -> None:
    import lasio

    las = lasio.LASFile()
    las.well["WELL"].value = "stickslip log"
    for channel in _present(log):
        name = "TIME" if channel == "time" else channel.upper()
        las.append_curve(name, log[channel], unit=LAS_UNITS[channel])
    with path.open("w") as handle:
        las.write(handle, version=2.0, fmt="%.17g")


def write_rrd(log: dict[str, np.ndarray], path: Path) -> None:
    import rerun as rr

    from rigkit.telemetry import TIMELINE

    recording = rr.RecordingStream("stickslip-log")
    recording.save(str(path))
    t_ns = np.round(log["time"] * 1e9).astype(np.int64)
    times = rr.TimeColumn(TIMELINE, duration=t_ns.astype("timedelta64[ns]"))
    for entity, channel in RRD_ENTITIES.items():
        if channel in log:
            recording.send_columns(
                entity, indexes=[times], columns=rr.Scalars.columns(scalars=log[channel])
            )
    recording.flush()
    recording.disconnect()


def write_can(log: dict[str, np.ndarray], path: Path) -> None:
    """The MWD's frames of each sample (``.asc`` or ``.blf``, by the suffix), encoded as the
    tool sends them (:func:`rigkit.wire.encode_mwd_frames`; the loads frame when the log has
    the torque and WOB)."""
    import can

    from rigkit.wire import BitMeasurement, encode_mwd_frames

    loads = "torque_on_bit" in log and "wob" in log
    torque = log["torque_on_bit"] if loads else np.zeros(log["time"].size)
    wob = log["wob"] if loads else np.zeros(log["time"].size)
    with can.Logger(str(path)) as writer:
        for i, t in enumerate(log["time"]):
            sample = BitMeasurement(
                round(t * 1e9), i, float(log["bit_speed"][i]), float(torque[i]), float(wob[i])
            )
            for frame in encode_mwd_frames(sample, with_loads=loads):
                writer(
                    can.Message(
                        timestamp=float(t),
                        arbitration_id=frame.arbitration_id,
                        is_extended_id=False,
                        data=frame.data,
                    )
                )


WRITERS = {
    ".csv": write_csv,
    ".mat": write_mat,
    ".las": write_las,
    ".rrd": write_rrd,
    ".asc": write_can,
    ".blf": write_can,
}


def write_log(log: dict[str, np.ndarray], path: Path) -> None:
    WRITERS[path.suffix.lower()](log, path)
