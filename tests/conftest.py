"""Shared fixtures.  Tests are marked by what they use (``tests/unit/test_marks.py`` holds
that true); those that start processes run without Rerun analytics or a systemd notify
socket, and in the full tier one after another in a session of their own
(``tests/full_tier.py``): two service pairs at once on two cores would measure the machine."""

from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

from rigkit.well import Well, default_well


@pytest.fixture(scope="session")
def well() -> Well:
    return default_well()


@pytest.fixture(scope="session")
def shared_run(tmp_path_factory):
    """``shared_run(name, transport, mode=None, duration=None)``: one run of a library
    scenario through the services, made once per session and read by every test that
    asks for the same (scenario, transport, mode, duration): (summary, run folder)."""
    from hil.harness.session import run_hil
    from hil.scenarios.scenario import load_scenario

    runs: dict[tuple[Any, ...], tuple[dict[str, Any], Path]] = {}

    def run(name, transport, mode=None, duration=None):
        key = (name, transport, mode, duration)
        if key not in runs:
            out = tmp_path_factory.mktemp(f"{name}-{transport}-{mode or 'own'}")
            with pytest.MonkeyPatch.context() as patch:
                patch.setenv("RERUN_ANALYTICS", "0")
                patch.delenv("NOTIFY_SOCKET", raising=False)
                summary = run_hil(load_scenario(name), transport, out, mode, duration)
            runs[key] = (summary, out)
        return runs[key]

    return run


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
