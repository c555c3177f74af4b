"""Shared fixtures.  Tests are marked by what they use (``tests/unit/test_marks.py`` holds
that true); those that start processes run without Rerun analytics or a systemd notify
socket, and, under pytest-xdist, one after another on one worker (the ``services``
group): two service pairs at once on two cores would measure the machine."""

from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path

import pytest

from rigkit.well import Well, default_well

SERVICES_GROUP = pytest.mark.xdist_group(name="services")


@pytest.fixture(scope="session")
def well() -> Well:
    return default_well()


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items):
    for item in items:
        if item.get_closest_marker("process") or item.get_closest_marker("realtime"):
            item.add_marker(SERVICES_GROUP)


@pytest.fixture(autouse=True)
def _quiet_services(request, monkeypatch):
    if request.node.get_closest_marker("process"):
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
