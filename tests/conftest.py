"""Shared fixtures; the tests that start real processes (``hil/``, ``security/``) get
their marker by folder and run without Rerun analytics or a systemd notify socket."""

from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path

import pytest

from rigkit.well import Well, default_well

PROCESS_FOLDERS = {"hil": pytest.mark.hil, "security": pytest.mark.security}


@pytest.fixture(scope="session")
def well() -> Well:
    return default_well()


def pytest_collection_modifyitems(items):
    for item in items:
        for folder, mark in PROCESS_FOLDERS.items():
            if os.sep + folder + os.sep in str(item.fspath):
                item.add_marker(mark)


@pytest.fixture(autouse=True)
def _quiet_services(request, monkeypatch):
    if any(request.node.get_closest_marker(name) for name in PROCESS_FOLDERS):
        monkeypatch.setenv("RERUN_ANALYTICS", "0")
        monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    yield


@pytest.fixture
def full_disk(tmp_path) -> tuple[Path, Path]:
    """A 1 MiB tmpfs filled to the brim (as root): the folder and its filler file."""
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    mount = tmp_path / "disk"
    mount.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)], check=True)
    try:
        filler = mount / "filler"
        with filler.open("wb") as f, contextlib.suppress(OSError):
            f.write(b"\0" * (2 << 20))
        yield mount, filler
    finally:
        subprocess.run(["umount", str(mount)], check=False)
