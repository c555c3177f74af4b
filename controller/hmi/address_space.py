"""The OPC UA standard address space, kept on disk between starts of the HMI.

asyncua builds the standard address space (the OPC UA nodeset) from generated code at
every start, about 3 s on a 2-core machine; from a shelf written by an earlier start it
loads its nodes lazily in about 0.2 s (``Server.init(shelf_file)``).  The shelf is kept
in the service's cache folder: systemd's ``CACHE_DIRECTORY`` (the units declare
``CacheDirectory=stickslip``), else ``$XDG_CACHE_HOME/stickslip`` or
``~/.cache/stickslip``, one per asyncua version.  It is written into a private folder and
moved into place whole, so services starting together never read half of one; a folder
that cannot be written, or a shelf that does not load, leaves the address space built as
asyncua builds it.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path

from asyncua import Server

log = logging.getLogger(__name__)

SHELF = "address_space"  # asyncua's shelf path; dbm writes SHELF.dat and SHELF.dir beside it


def cache_folder() -> Path:
    """Where the shelf is kept (see the module's docstring)."""
    if os.environ.get("CACHE_DIRECTORY"):
        return Path(os.environ["CACHE_DIRECTORY"].split(":")[0])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "stickslip"


def shelf_folder(root: Path) -> Path:
    return root / f"opcua-{version('asyncua')}"


async def _built(make: Callable[[], Server]) -> Server:
    """A server from ``make``, its address space built as asyncua builds it."""
    server = make()
    await server.init()
    return server


async def initialised_server(make: Callable[[], Server], root: Path) -> tuple[Server, str]:
    """A server from ``make`` with its address space initialised (``Server.init``) from the
    shelf kept under ``root``, or built and kept there for the next start; and how it was
    made: ``loaded``, ``built and kept`` or ``built``."""
    shelf = shelf_folder(root) / SHELF
    if shelf.is_file():
        server = make()
        try:
            await server.init(shelf)
            return server, "loaded"
        except Exception as error:  # any shelf that does not load is rebuilt
            log.warning("OPC UA: the kept address space %s does not load (%s)", shelf, error)
            shutil.rmtree(shelf.parent, ignore_errors=True)
    try:
        root.mkdir(parents=True, exist_ok=True)
        private = Path(tempfile.mkdtemp(prefix=".building-", dir=root))
    except OSError:
        return await _built(make), "built"
    try:
        server = make()
        await server.init(private / SHELF)
        (private / SHELF).touch()  # asyncua looks for the path itself before it loads one
    except OSError as error:  # the shelf could not be written: build without one
        log.warning("OPC UA: the address space is not kept (%s)", error)
        shutil.rmtree(private, ignore_errors=True)
        return await _built(make), "built"
    try:
        private.rename(shelf.parent)
        return server, "built and kept"
    except OSError:  # another service kept one first
        shutil.rmtree(private, ignore_errors=True)
        return server, "built"
