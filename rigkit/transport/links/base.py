"""The MWD link seam: how bit-speed samples travel from the tool, and the registry by name.

A link is a :class:`MwdLink` subclass registered with :func:`register_link`: its
``name`` (``[mwd] transport``), its settings table (``TABLE``, a top-level table of both
services' configs, declared by ``Settings``; None when it needs none of its own), the
width of the sample counter it carries (``sequence_modulo``), how it opens its channels on
what the services give it (:class:`LinkEnds`), and its codec: the plant's tool encodes a
:class:`~rigkit.wire.BitMeasurement` into the link's items, the controller decodes each
item into a :class:`~rigkit.wire.BitReading` (or :class:`~rigkit.wire.DecodedLoads`,
which the law does not use) or a :class:`ClockReading`.  A link also carries the clock
exchange (:mod:`controller.clock_sync`): the controller's
:class:`~rigkit.wire.ClockProbe` down to the tool, the tool's
:class:`~rigkit.wire.ClockReply` up with the samples (so lockstep counts it as an MWD
item).  Neither service names a link; a new one is one module and its registration in
:mod:`rigkit.transport.links`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from rigkit.settings import Settings, tables_from
from rigkit.transport.channel import Channel
from rigkit.transport.zenoh import ZenohSession
from rigkit.wire import BitMeasurement, BitReading, ClockProbe, ClockReply, DecodedLoads


@dataclass(frozen=True)
class ClockReading:
    """The tool's clock ``tool_ns`` when probe ``probe_id`` (modulo 256 on CAN) arrived."""

    tool_ns: int
    probe_id: int


Uplink = BitReading | DecodedLoads | ClockReading


@dataclass(frozen=True)
class LinkEnds:
    """What a link may open its channels on: the services' link tables by name (``tables``)
    and their Zenoh session."""

    tables: Mapping[str, Any]
    zenoh: ZenohSession | None

    def table(self, name: str) -> Any:
        return self.tables[name]


class MwdLink:
    """One MWD link: see the module docstring for what each method does."""

    name: ClassVar[str]
    TABLE: ClassVar[str | None] = None
    Settings: ClassVar[type[Settings] | None] = None
    sequence_modulo: ClassVar[int]

    def open(self, ends: LinkEnds, sending: bool) -> Channel[Any]:
        """The uplink's channel: the tool's end (``sending``) or the controller's."""
        raise NotImplementedError

    def open_downlink(self, ends: LinkEnds, uplink: Channel[Any], tool_side: bool) -> Channel[Any]:
        """The channel clock probes travel down (it may be ``uplink`` itself)."""
        raise NotImplementedError

    def encode(self, m: BitMeasurement, with_loads: bool) -> list[Any]:
        raise NotImplementedError

    def decode(self, item: Any, arrival_ns: int) -> Uplink:
        """One item as the controller reads it; :class:`~rigkit.wire.WireError` if malformed."""
        raise NotImplementedError

    def encode_probe(self, probe: ClockProbe) -> Any:
        raise NotImplementedError

    def decode_probe(self, item: Any, arrival_ns: int) -> ClockProbe:
        raise NotImplementedError

    def encode_reply(self, reply: ClockReply) -> Any:
        raise NotImplementedError


L = TypeVar("L", bound=type[MwdLink])
LINKS: dict[str, type[MwdLink]] = {}


def register_link(cls: L) -> L:
    """Make a link selectable by its ``name`` as ``[mwd] transport``."""
    if cls.TABLE is not None and cls.Settings is None:
        raise TypeError(f"link {cls.name!r}: a TABLE needs its Settings")
    LINKS[cls.name] = cls
    return cls


def mwd_link(name: str) -> MwdLink:
    try:
        return LINKS[name]()
    except KeyError:
        raise ValueError(f"mwd.transport: one of {tuple(LINKS)}, got {name!r}") from None


class LinkTables:
    """A service config's link tables (``[can]``, ...): one for every registered link that
    has one, checked like any other table, its defaults where the file gives none."""

    TABLES: ClassVar[str] = "links"
    links: dict[str, Any]

    @classmethod
    def table_classes(cls) -> dict[str, type[Settings]]:
        return link_tables()

    def check_link_tables(self, fields: list[str]) -> None:
        tables = tables_from(self.links, link_tables(), "", fields)
        object.__setattr__(self, "links", tables)

    def link_settings(self, table: str) -> Any:
        """The table's settings: as given, else its defaults."""
        given = self.links.get(table)
        return given if given is not None else link_tables()[table]()

    def link_ends(self, zenoh: ZenohSession | None) -> LinkEnds:
        return LinkEnds({name: self.link_settings(name) for name in link_tables()}, zenoh)


def link_tables() -> dict[str, type[Settings]]:
    """The settings table of every registered link that has one, by table name."""
    return {
        cls.TABLE: cls.Settings
        for cls in LINKS.values()
        if cls.TABLE is not None and cls.Settings is not None
    }
