"""Configs a service used to accept and then crash on: each is now refused at load, one
line naming the key on stderr, exit status 2, and nothing written."""

from __future__ import annotations

import socket
import subprocess
from pathlib import Path

import pytest

from hil.harness.session import dump_toml, entry_point

pytestmark = [pytest.mark.process]

CONTROLLER = {
    "loop.duration_s": ("loop", "duration_s", 1e300),
    "law.tau": ("law", "tau", 1e300),
    "law.actuation_lead_s": ("law", "actuation_lead_s", 1e300),
    "safety.max_extrapolation_s": ("safety", "max_extrapolation_s", 1e300),
    "trace.flush_rows": ("trace", "flush_rows", 100_000_000),
    "safety.min_speed": ("safety", "min_speed", -1.0),
    "safety.max_speed": ("safety", "max_speed", 1e6),
    "trace.stats_path": ("trace", "stats_path", "/nonexistent/stats.json"),
    "can.interface": ("can", "interface", "abc"),
}
PLANT = {
    "mwd.sample_rate_hz": ("mwd", "sample_rate_hz", 1e-300),
    "scenario.seed": ("scenario", "seed", -1),
    "trace.trace_path": ("trace", "trace_path", "/nonexistent/plant_trace.npz"),
    "string.length_m": ("scenario", "well", "WELL"),
}


def _run(service, tmp_path, config, *extra):
    config.setdefault("trace", {}).setdefault("rrd_path", str(tmp_path / "out.rrd"))
    config["trace"].setdefault("stats_path", str(tmp_path / "stats.json"))
    config.setdefault("zenoh", {}).setdefault("listen", [])
    path = tmp_path / "service.toml"
    path.write_text(dump_toml(config))
    before = set(tmp_path.iterdir())
    done = subprocess.run(
        [*entry_point(f"stickslip-{service}"), "--config", str(path), *extra],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert set(tmp_path.iterdir()) == before, "nothing may be written"
    return done


def _refused(done, key):
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and key in lines[0], done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("key", sorted(CONTROLLER))
def test_the_controller_refuses_at_load(tmp_path, key):
    section, name, value = CONTROLLER[key]
    _refused(_run("controller", tmp_path, {section: {name: value}}), key)


@pytest.mark.parametrize("key", sorted(PLANT))
def test_the_plant_refuses_at_load(tmp_path, key):
    section, name, value = PLANT[key]
    if value == "WELL":
        well = Path(__file__).parents[2] / "rigkit" / "default_well.toml"
        text = well.read_text().replace("length_m = 1172.0", "length_m = 1e7")  # 10 000 km
        value = str(tmp_path.parent / f"{tmp_path.name}-far.toml")
        Path(value).write_text(text)
    _refused(_run("plant", tmp_path, {section: {name: value}}), key)


def test_a_binary_config_a_bad_log_level_and_a_busy_port(tmp_path):
    binary = tmp_path.parent / f"{tmp_path.name}.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage\x81")
    done = subprocess.run(
        [*entry_point("stickslip-controller"), "--config", str(binary)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    _refused(done, "not UTF-8")
    done = _run("controller", tmp_path, {}, "--log-level", "garbage")
    assert done.returncode == 2 and "--log-level" in done.stderr
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = _run("controller", tmp_path, {"zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]}})
    _refused(done, "address already in use")
