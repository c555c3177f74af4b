"""Traces never stop control and lose next to nothing: a controller killed with SIGKILL
(its trace made whole by ``stickslip repair``, with the rows its tail file kept), and one
started on a full disk, against the real services."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from hil.cli import main
from hil.harness.session import HilSession, dump_toml, entry_point
from hil.review.repair import verifies
from hil.review.rrd import read_rrd
from hil.scenarios.scenario import scenario_from_mapping


@pytest.mark.process
def test_sigkill_loses_at_most_a_tenth_of_a_second_of_trace(tmp_path):
    scenario = scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": 12.0},
            "law": {"mode": "product", "setpoint": 8.0},
            "loop": {"rate_hz": 200.0, "mode": "realtime"},
        },
        "kill",
    )
    with HilSession(scenario, "zenoh", tmp_path) as run:
        time.sleep(6.0)
        killed_at = (time.monotonic_ns() - run.layout.epoch_ns) * 1e-9
        run.kill("controller")  # SIGKILL: nothing is flushed on the way out
        time.sleep(1.0)
        plant_killed_at = (time.monotonic_ns() - run.layout.epoch_ns) * 1e-9
        run.kill("plant")
    for name, at in (("controller", killed_at), ("plant", plant_killed_at)):
        path = tmp_path / f"{name}.rrd"
        assert not verifies(path)  # torn: no footer
        assert main(["repair", str(path)]) == 0
        assert verifies(path)
        series = read_rrd(path).series
        t, _ = series[f"{name}/command" if name == "controller" else "plant/bit_speed"]
        assert at - 0.1 <= t[-1] * 1e-9 <= at, name
        assert (t[1:] > t[:-1]).all()  # each row once, in order
    plant_t, _ = read_rrd(tmp_path / "plant.rrd").series["plant/bit_speed"]
    assert plant_t[-1] * 1e-9 >= killed_at  # the plant wrote on to its own SIGKILL


@pytest.mark.process
@pytest.mark.root
def test_a_controller_on_a_full_disk_starts_and_runs(tmp_path, full_disk):
    disk, _ = full_disk
    config = tmp_path / "controller.toml"
    stats = tmp_path / "stats.json"
    config.write_text(
        dump_toml(
            {
                "loop": {"mode": "realtime", "duration_s": 3.0},
                "zenoh": {"listen": [], "connect": []},
                "trace": {"rrd_path": str(disk / "controller.rrd"), "stats_path": str(stats)},
            }
        )
    )
    done = subprocess.run(
        [*entry_point("stickslip-controller"), "--config", str(config)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert "READY" in done.stdout
    trace = json.loads(stats.read_text())["trace"]
    assert "No space left" in trace["degraded"] and trace["rows_dropped"] > 0
    assert "trace:" in done.stderr  # logged, once
