"""The channels a drilling log carries, the units they come in, and ``--map`` specs.

A log's columns are named ``channel_unit`` as the project's own CSVs write them
(``bit_speed_rad_s``, ``surface_torque_n_m``, ``t_s``), ``channel [unit]`` or
``channel (unit)``; ``--map CHANNEL=COLUMN[:UNIT]`` names any other column.  Every value is
converted to SI (rad/s, N m, N, s) as it is read.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from hil.units import FT_LBF_PER_N_M, KLBF_PER_N

CHANNELS = ("time", "bit_speed", "surface_speed", "surface_torque", "torque_on_bit", "wob")
KINDS = {
    "time": "time",
    "bit_speed": "speed",
    "surface_speed": "speed",
    "surface_torque": "torque",
    "torque_on_bit": "torque",
    "wob": "force",
}
ALIASES = {  # the column names recognised without --map (besides the channel's own name)
    "time": ("t", "time"),
    "bit_speed": ("bit_speed",),
    "surface_speed": ("surface_speed",),
    "surface_torque": ("surface_torque",),
    "torque_on_bit": ("torque_on_bit", "tob"),
    "wob": ("wob", "weight_on_bit"),
}
FT_LBF_N_M = 1.0 / FT_LBF_PER_N_M
KLBF_N = 1.0 / KLBF_PER_N
UNITS: dict[str, tuple[str, float]] = {  # spelling -> (kind, factor to SI)
    "rad/s": ("speed", 1.0),
    "rpm": ("speed", 2.0 * math.pi / 60.0),
    "n m": ("torque", 1.0),
    "kn m": ("torque", 1e3),
    "ft lbf": ("torque", FT_LBF_N_M),
    "n": ("force", 1.0),
    "kn": ("force", 1e3),
    "klbf": ("force", KLBF_N),
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
}
_SPELLINGS = {  # other spellings of the same units, after lower-casing
    "rad_s": "rad/s",
    "rad/sec": "rad/s",
    "n_m": "n m",
    "n.m": "n m",
    "nm": "n m",
    "n*m": "n m",
    "kn_m": "kn m",
    "kn.m": "kn m",
    "knm": "kn m",
    "ft_lbf": "ft lbf",
    "ft.lbf": "ft lbf",
    "ft-lbf": "ft lbf",
    "ftlbf": "ft lbf",
    "lbf ft": "ft lbf",
    "sec": "s",
}
SI_UNIT = {"time": "s", "speed": "rad/s", "torque": "N m", "force": "N"}


def si_unit(channel: str) -> str:
    """The unit the project keeps ``channel`` in."""
    return SI_UNIT[KINDS[channel]]


class LogError(ValueError):
    """The log or the flags that read it cannot be used as given (exit 2)."""


def unit_factor(unit: str, channel: str) -> float:
    """The factor taking ``channel``'s values in ``unit`` to SI; a unit of another kind or
    one not known is refused, naming the units the channel takes."""
    spelled = " ".join(unit.strip().lower().split())
    spelled = _SPELLINGS.get(spelled, spelled)
    kind = KINDS[channel]
    known = UNITS.get(spelled)
    if known is None or known[0] != kind:
        allowed = ", ".join(name for name, (k, _) in UNITS.items() if k == kind)
        raise LogError(f"{channel}: cannot read the unit {unit!r} (a {kind} in {allowed})")
    return known[1]


def is_unit(text: str, channel: str) -> bool:
    try:
        unit_factor(text, channel)
    except LogError:
        return False
    return True


_BRACKETED = re.compile(r"^(?P<name>.+?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


def split_column(column: str, channel: str) -> str | None:
    """The unit a column's name gives ``channel`` (``bit_speed_rpm``, ``t [ms]``), or None
    when the name is not one of that channel's."""
    name = column.strip()
    bracketed = _BRACKETED.match(name)
    for alias in ALIASES[channel]:
        if bracketed and bracketed["name"].strip().lower() == alias:
            return bracketed["unit"]
        if name.lower().startswith(alias + "_"):
            rest = name[len(alias) + 1 :]
            if is_unit(rest, channel):
                return rest
    return None


@dataclass(frozen=True)
class ChannelMap:
    """``--map CHANNEL=COLUMN[:UNIT]``: the column holding a channel, and its unit when
    the column's name does not say it."""

    channel: str
    column: str
    unit: str | None = None

    @classmethod
    def parse(cls, text: str) -> ChannelMap:
        channel, sep, rest = text.partition("=")
        channel = channel.strip()
        if not sep or not rest.strip():
            raise LogError(f"--map {text!r}: expected CHANNEL=COLUMN[:UNIT]")
        if channel not in CHANNELS:
            raise LogError(
                f"--map {text!r}: unknown channel {channel!r} (one of {', '.join(CHANNELS)})"
            )
        column, colon, unit = rest.rpartition(":")
        if not colon:
            return cls(channel, rest.strip())
        unit_factor(unit, channel)  # a unit that cannot be parsed is refused here
        return cls(channel, column.strip(), unit.strip())
