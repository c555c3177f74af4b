"""The sd_notify protocol against a fake NOTIFY_SOCKET: ready, watchdog cadence, stopping,
and a stalled loop that stops the pings (systemd would then kill it)."""

from __future__ import annotations

import itertools
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from hil.harness.session import entry_point, free_port


def _listen(path: Path) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(0.05)
    return sock


def _collect(sock: socket.socket, seconds: float) -> list[tuple[float, str]]:
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            data = sock.recv(4096).decode()
        except TimeoutError:
            continue
        out += [(time.monotonic(), line) for line in data.splitlines()]
    return out


def _collect_past_ready(sock: socket.socket, after_s: float) -> list[tuple[float, str]]:
    """Everything up to READY=1 (however slow the start on a loaded machine), then
    `after_s` more seconds."""
    out: list[tuple[float, str]] = []
    deadline = time.monotonic() + 60.0
    while not any(m == "READY=1" for _, m in out) and time.monotonic() < deadline:
        out += _collect(sock, 0.2)
    return out + _collect(sock, after_s)


def _start_controller(
    tmp_path: Path, *settings: str
) -> tuple[subprocess.Popen[str], socket.socket]:
    sock = _listen(tmp_path / "notify.sock")
    env = {
        **os.environ,
        "NOTIFY_SOCKET": str(tmp_path / "notify.sock"),
        "WATCHDOG_USEC": "400000",
        "RERUN_ANALYTICS": "0",
    }
    args = [
        *entry_point("stickslip-controller"),
        "--set",
        "mwd.transport=zenoh",
        "--set",
        f'zenoh.connect=["tcp/127.0.0.1:{free_port()}"]',
        "--set",
        f"trace.rrd_path={tmp_path / 'c.rrd'}",
        *settings,
    ]
    proc = subprocess.Popen(
        args,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        start_new_session=True,
    )
    return proc, sock


@pytest.mark.network
@pytest.mark.process
def test_ready_watchdog_cadence_and_stopping(tmp_path):
    proc, sock = _start_controller(tmp_path)
    try:
        messages = _collect_past_ready(sock, 5.0)
        ready = [t for t, m in messages if m == "READY=1"]
        assert len(ready) == 1
        pings = [t for t, m in messages if m == "WATCHDOG=1" and t > ready[0]]
        gaps = [b - a for a, b in itertools.pairwise(pings)]
        assert len(pings) >= 10
        assert max(gaps) < 0.4  # within WATCHDOG_USEC
        assert min(gaps) > 0.1  # paced at about half of it, not once per tick
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(15) == 0
        assert any(m == "STOPPING=1" for _, m in _collect(sock, 0.5))
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        sock.close()


@pytest.mark.network
@pytest.mark.process
def test_a_stalled_loop_stops_the_watchdog(tmp_path):
    proc, sock = _start_controller(tmp_path, "--set", "loop.fault_stall_after_s=2.0")
    try:
        messages = _collect_past_ready(sock, 6.0)
        window_end = time.monotonic()
        ready = next(t for t, m in messages if m == "READY=1")
        pings = [t for t, m in messages if m == "WATCHDOG=1"]
        assert pings and pings[-1] < ready + 3.0
        assert window_end - pings[-1] > 2.5  # silent for six WATCHDOG_USEC periods
        assert proc.poll() is None  # alive but silent: systemd's WatchdogSec would kill it
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        sock.close()
