"""A map on a Dask distributed cluster (a scheduler and two workers on loopback, started
here) gives the local pool's cells, cell for cell, and resumes like it."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.cli import main

pytestmark = [pytest.mark.network, pytest.mark.process]

DASK = str(Path(sys.executable).with_name("dask"))
LOOPBACK_ONLY = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
STUDIES = Path(__file__).resolve().parents[2] / "docs" / "studies.md"


def test_the_cluster_docs_studies_md_shows_is_the_one_run_here():
    """docs/studies.md's loopback-only scheduler and workers, flag for flag (its ports
    chosen free here, the map pointed at them)."""
    block = STUDIES.read_text().split('LOOPBACK="', 1)[1].split("```", 1)[0]
    flags, commands = block.split('"\n', 1)
    assert flags.split() == LOOPBACK_ONLY
    lines = [line.rstrip(" &") for line in commands.strip().splitlines()]
    assert lines[0] == ".venv/bin/dask scheduler --port 8786 $LOOPBACK"
    assert lines[1] == (
        ".venv/bin/dask worker tcp://127.0.0.1:8786 --nworkers 2 --nthreads 1 $LOOPBACK"
    )
    assert lines[2].startswith(".venv/bin/stickslip map --controller product --scheduler ")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def listening_addresses(pids: set[int]) -> list[str]:
    """Where these processes and their children listen."""
    import psutil

    family = {
        p for pid in pids for p in [pid, *(c.pid for c in psutil.Process(pid).children(True))]
    }
    return [
        f"{c.laddr.ip}:{c.laddr.port}"
        for c in psutil.net_connections("tcp")
        if c.status == psutil.CONN_LISTEN and c.pid in family
    ]


@pytest.fixture
def cluster(tmp_path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    logs = [open(tmp_path / name, "w") for name in ("scheduler.log", "workers.log")]  # noqa: SIM115
    scheduler = subprocess.Popen(
        [DASK, "scheduler", "--port", str(port), *LOOPBACK_ONLY], stdout=logs[0], stderr=logs[0]
    )
    workers = subprocess.Popen(
        [DASK, "worker", address, "--nworkers", "2", "--nthreads", "1", *LOOPBACK_ONLY],
        stdout=logs[1],
        stderr=logs[1],
    )
    try:
        from distributed import Client

        deadline = time.monotonic() + 60.0
        with Client(address, timeout=30) as client:
            while len(client.scheduler_info()["workers"]) < 2:
                assert time.monotonic() < deadline, (tmp_path / "workers.log").read_text()
                time.sleep(0.2)
        yield address, {scheduler.pid, workers.pid}
    finally:
        for process in (workers, scheduler):
            process.terminate()
        for process in (workers, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
        for log in logs:
            log.close()


def test_the_cluster_gives_the_local_pools_cells(tmp_path, cluster):
    address, pids = cluster
    flags = ["map", "--controller", "product", "--omega0", "3:12:5", "--wob",
             "70000:120000:6", "--duration", "20"]  # fmt: skip
    assert main([*flags, "--out", str(tmp_path / "local"), "--workers", "2"]) == 0
    assert main([*flags, "--out", str(tmp_path / "dask"), "--scheduler", address]) == 0
    local = json.loads((tmp_path / "local" / "map.json").read_text())
    remote = json.loads((tmp_path / "dask" / "map.json").read_text())
    assert len(local["cells"]) == 30
    assert remote["cells"] == local["cells"]
    # the cells differ from each other: the equality above is not of constants
    assert len({json.dumps(c) for c in local["cells"]}) == 30
    assert len({c["stick_fraction"] for c in local["cells"]}) > 1
    # resumed on the cluster after losing half its cells: the same map again
    lines = (tmp_path / "dask" / "cells.jsonl").read_text().splitlines()
    (tmp_path / "dask" / "cells.jsonl").write_text("\n".join(lines[:12]) + "\n")
    assert main([*flags, "--out", str(tmp_path / "dask"), "--scheduler", address]) == 0
    resumed = json.loads((tmp_path / "dask" / "map.json").read_text())
    assert resumed["cells"] == local["cells"]
    listening = listening_addresses(pids)
    assert len(listening) >= 3  # the scheduler and two workers at least
    assert all(address.startswith("127.0.0.1:") for address in listening), listening
