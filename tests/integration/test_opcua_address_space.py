"""The OPC UA standard address space kept between starts: built and kept once, loaded
after, rebuilt from a shelf that does not load (asyncua's own, a build of some 6 s: the
full tier), built without one where nothing can be written or kept; every way serves the
standard nodes."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import ClassVar

import pytest
from asyncua import Server, ua

from controller.hmi.address_space import SHELF, cache_folder, initialised_server, shelf_folder


async def _made(root: Path) -> tuple[str, str]:
    server, made = await initialised_server(Server, root)
    node = server.get_node(ua.NodeId(ua.ObjectIds.Server_ServerStatus_State))
    state = await node.read_browse_name()
    return made, state.Name


@pytest.mark.slow
def test_a_shelf_that_does_not_load_is_rebuilt_kept_and_loaded_after(tmp_path):
    folder = shelf_folder(tmp_path)
    folder.mkdir()
    (folder / SHELF).touch()
    (folder / f"{SHELF}.dir").write_text("not a shelf\n")
    (folder / f"{SHELF}.dat").write_bytes(b"\x00" * 64)
    assert asyncio.run(_made(tmp_path)) == ("built and kept", "State")
    assert (folder / SHELF).is_file() and (folder / f"{SHELF}.dat").stat().st_size > 1e6
    assert not list(tmp_path.glob(".building-*"))
    assert asyncio.run(_made(tmp_path)) == ("loaded", "State")


class FakeServer:
    """Records the shelf ``init`` is given; loads it or writes it as asyncua does, or
    fails to load (``ValueError``) or to write (``OSError``) as asked."""

    made: ClassVar[list[Path | None]] = []

    def __init__(self, fail_load: bool, fail_write: bool) -> None:
        self.fail_load, self.fail_write = fail_load, fail_write

    async def init(self, shelf: Path | None = None) -> None:
        FakeServer.made.append(shelf)
        if shelf is not None and shelf.is_file() and self.fail_load:
            raise ValueError("not a shelf")
        if shelf is not None and not shelf.is_file():
            if self.fail_write:
                raise OSError("disk full")
            shelf.with_suffix(".dat").write_bytes(b"nodes")


def _fake(root: Path, fail_load: bool = False, fail_write: bool = False) -> str:
    FakeServer.made = []
    return asyncio.run(initialised_server(lambda: FakeServer(fail_load, fail_write), root))[1]


def test_a_kept_shelf_is_loaded_and_one_being_built_is_never_read(tmp_path):
    assert _fake(tmp_path) == "built and kept"
    built = FakeServer.made[0]
    assert built is not None and built.parent.name.startswith(".building-")
    assert not built.parent.exists() and (shelf_folder(tmp_path) / f"{SHELF}.dat").is_file()
    assert _fake(tmp_path) == "loaded" and FakeServer.made == [shelf_folder(tmp_path) / SHELF]


def test_a_folder_that_cannot_be_written_builds_without_a_shelf(tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("")
    assert _fake(blocked / "cache") == "built" and FakeServer.made == [None]


def test_a_shelf_that_cannot_be_written_is_built_again_without_one(tmp_path):
    assert _fake(tmp_path, fail_write=True) == "built"
    assert FakeServer.made[-1] is None and not list(tmp_path.iterdir())


def test_a_kept_shelf_that_fails_to_load_is_removed_and_built_again(tmp_path):
    (shelf_folder(tmp_path)).mkdir()
    (shelf_folder(tmp_path) / SHELF).touch()
    assert _fake(tmp_path, fail_load=True) == "built and kept"
    assert FakeServer.made[0] == shelf_folder(tmp_path) / SHELF
    assert (shelf_folder(tmp_path) / f"{SHELF}.dat").read_bytes() == b"nodes"


@pytest.mark.parametrize(
    ("env", "expected"),
    [
        ({"CACHE_DIRECTORY": "/var/cache/stickslip:/var/cache/other"}, "/var/cache/stickslip"),
        ({"XDG_CACHE_HOME": "/home/driller/.cache"}, "/home/driller/.cache/stickslip"),
    ],
)
def test_the_cache_folder_is_the_services_own(monkeypatch, env, expected):
    for name in ("CACHE_DIRECTORY", "XDG_CACHE_HOME"):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert cache_folder() == Path(expected)
