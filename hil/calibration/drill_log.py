"""A drilling log as the calibration reads it: one time base and its channels in SI.

:func:`load_log` reads a file (:mod:`hil.calibration.log_formats`), finds each channel by
``--map`` or by its column's name, converts it to SI, and puts channels that carry their
own time stamps (``.rrd`` entities, CAN signals) on the bit speed's time base.  A table's
time must rise strictly; NaN samples stay NaN (the cleaning masks them as glitches).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.calibration.channels import (
    ALIASES,
    CHANNELS,
    ChannelMap,
    LogError,
    split_column,
    unit_factor,
)
from hil.calibration.log_formats import Series, read_series

MIN_SAMPLES = 50


@dataclass(frozen=True)
class DrillLog:
    """``t`` [s] as the log gives it, and the channels it has, in SI."""

    source: str
    t: np.ndarray
    channels: dict[str, np.ndarray]
    unread: str = ""  # columns named like a channel in a unit not known, for errors

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def span(self) -> tuple[float, float]:
        return float(self.t[0]), float(self.t[-1])

    def has(self, channel: str) -> bool:
        return channel in self.channels

    def within(self, window: tuple[float, float]) -> np.ndarray:
        return (self.t >= window[0]) & (self.t <= window[1])


def _find(
    series: Sequence[Series], channel: str, mapped: ChannelMap | None
) -> tuple[Series, float] | None:
    """The series holding ``channel`` and its factor to SI, or None if the log has none."""
    if mapped is not None:
        matches = [s for s in series if s.name == mapped.column]
        if not matches:
            names = ", ".join(s.name for s in series)
            raise LogError(f"--map {channel}={mapped.column}: no such column in the log ({names})")
        found = matches[0]
        unit = mapped.unit or found.unit or split_column(found.name, channel)
        if unit is None:
            raise LogError(
                f"{channel}: column {found.name!r} does not say its unit; give it as "
                f"--map {channel}={found.name}:UNIT"
            )
        return found, unit_factor(unit, channel)
    for found in series:
        name = found.name.strip().lower()
        if name in ALIASES[channel]:
            if found.unit is None:
                raise LogError(
                    f"{channel}: column {found.name!r} does not say its unit; name it "
                    f"{found.name}_UNIT or give --map {channel}={found.name}:UNIT"
                )
            return found, unit_factor(found.unit, channel)
        unit = split_column(found.name, channel)
        if unit is not None:
            return found, unit_factor(unit, channel)
    return None


def near_misses(series: Sequence[Series]) -> str:
    """Columns named like a channel whose unit cannot be read, as a clause for an error."""
    misses = []
    for s in series:
        for channel in CHANNELS:
            for alias in ALIASES[channel]:
                rest = s.name[len(alias) + 1 :]
                if (
                    len(alias) > 1
                    and s.name.lower().startswith(alias + "_")
                    and split_column(s.name, channel) is None
                ):
                    misses.append(f"{s.name!r} (a {channel} in a unit not known: {rest!r})")
    return f"; columns not read: {', '.join(misses)}" if misses else ""


def _check_time(t: np.ndarray, source: str) -> None:
    if t.size < MIN_SAMPLES:
        raise LogError(f"{source}: {t.size} samples; a log needs at least {MIN_SAMPLES}")
    if not np.all(np.isfinite(t)):
        row = int(np.flatnonzero(~np.isfinite(t))[0])
        raise LogError(f"time: not a number at row {row}")
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        row = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise LogError(
            f"time: not increasing at row {row} (t = {t[row - 1]:.6g} s, then {t[row]:.6g} s)"
        )


def resolve_log(series: Sequence[Series], maps: Sequence[ChannelMap], source: str) -> DrillLog:
    """The log's channels in SI on one time base."""
    by_channel = {m.channel: m for m in maps}
    found = {c: _find(series, c, by_channel.get(c)) for c in CHANNELS}
    present = {c: f for c, f in found.items() if f is not None and c != "time"}
    if not present:
        raise LogError(
            f"{source}: no channel found (columns: {', '.join(s.name for s in series)})"
            + near_misses(series)
        )
    timed = [s for s, _ in present.values() if s.t is not None]
    if timed:  # each series with its own stamps: put them on the bit speed's (or the first's)
        base_series = present.get("bit_speed", next(iter(present.values())))[0]
        assert base_series.t is not None
        order = np.argsort(base_series.t, kind="stable")
        t = base_series.t[order]
        keep = np.concatenate([[True], np.diff(t) > 0.0])
        t = t[keep]
        _check_time(t, source)
        channels = {}
        for channel, (s, factor) in present.items():
            st = s.t if s.t is not None else t
            o = np.argsort(st, kind="stable")
            values = np.interp(t, st[o], s.values[o] * factor, left=np.nan, right=np.nan)
            channels[channel] = values
        return DrillLog(source, t, channels, near_misses(series))
    time = found["time"]
    if time is None:
        raise LogError(f"{source}: no time column; name it t_s or give --map time=COLUMN:UNIT")
    t = time[0].values * time[1]
    _check_time(t, source)
    channels = {c: s.values * factor for c, (s, factor) in present.items()}
    return DrillLog(source, t, channels, near_misses(series))


def load_log(path: str | Path, maps: Sequence[ChannelMap] = ()) -> DrillLog:
    """The log at ``path`` read as ``maps`` say (the rest found by their names)."""
    path = Path(path)
    return resolve_log(read_series(path), maps, str(path))
