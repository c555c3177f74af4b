"""A bad config through each service's entry point, as systemd starts it: refused at load,
one line naming the key on stderr, exit status 2, and nothing written."""

from __future__ import annotations

import socket
import subprocess

import pytest

from hil.harness.session import dump_toml, entry_point

pytestmark = [pytest.mark.process]


def _run(service, tmp_path, config, *extra):
    if service != "router":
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


@pytest.mark.parametrize(
    ("service", "config", "named"),
    [
        ("controller", {"safety": {"max_speed": 1e6}}, "safety.max_speed"),
        ("plant", {"scenario": {"seed": -1}}, "scenario.seed"),
        ("router", {"access": {"controllers": [""]}}, "access.controllers"),
    ],
)
def test_each_service_refuses_a_bad_config_through_its_entry_point(
    tmp_path, service, config, named
):
    """Once per service, as systemd starts it; every key's refusal is checked in process
    (tests/integration/test_config_refusals.py)."""
    if service == "router":
        config["access"]["enabled"] = False
    _refused(_run(service, tmp_path, config), named)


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


@pytest.mark.parametrize("rotating", [False, True], ids=["one-file", "rotating"])
def test_a_busy_hmi_port_stops_the_start_with_one_line_and_no_trace(tmp_path, rotating):
    """The trace is open by the time the HMI binds its port: a start that fails there
    deletes its files (the trace, its tail and its line in the starts' ledger)."""
    config = {"hmi": {"web": True}, "mwd": {"transport": "zenoh"}}
    if rotating:
        config["trace"] = {"rrd_path": str(tmp_path / "controller-{start}.rrd")}
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        config["hmi"]["web_port"] = busy.getsockname()[1]
        done = _run("controller", tmp_path, config)
    _refused(done, "the HMI servers did not start")


@pytest.mark.parametrize("service", ["controller", "plant"])
@pytest.mark.parametrize(
    ("mode", "content", "says"),
    [
        (0o644, "ab" * 32, "readable by others"),
        (0o600, "not a key", "must hold 64 hex digits"),
    ],
)
def test_a_command_key_shared_or_malformed_stops_the_service_before_it_writes(
    tmp_path, service, mode, content, says
):
    """The writer's key (controller) and the gateway's copy (plant), as systemd starts
    them: one line naming the key's setting, exit 2, no trace."""
    key = tmp_path / "writer-1.key"
    key.write_text(content)
    key.chmod(mode)
    if service == "controller":
        config, named = {"command": {"key_file": str(key)}}, "command.key_file"
    else:
        config, named = {"gateway": {"writer_keys": {"1": str(key)}}}, "gateway.writer_keys.1"
    done = _run(service, tmp_path, config)
    _refused(done, named)
    assert says in done.stderr
