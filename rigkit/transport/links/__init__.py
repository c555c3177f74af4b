"""The MWD links by name (:data:`LINKS`); see :mod:`.base` for the seam.

Registering a link is one line here: the import of its module.
"""

from __future__ import annotations

from dataclasses import dataclass

from rigkit.settings import Settings, setting
from rigkit.transport.links import can_link, zenoh_link
from rigkit.transport.links.base import (
    LINKS,
    ClockReading,
    LinkEnds,
    LinkTables,
    MwdLink,
    Uplink,
    link_tables,
    mwd_link,
    register_link,
)


def _link_names() -> tuple[str, ...]:
    return tuple(LINKS)


@dataclass(frozen=True)
class MwdLinkSettings(Settings):
    """The controller's ``[mwd]`` table: ``transport``, the MWD link by name."""

    SECTION = "mwd"

    transport: str = setting("can", choices=_link_names, help="the MWD link by name")


__all__ = [
    "LINKS",
    "ClockReading",
    "LinkEnds",
    "LinkTables",
    "MwdLink",
    "MwdLinkSettings",
    "Uplink",
    "can_link",
    "link_tables",
    "mwd_link",
    "register_link",
    "zenoh_link",
]
