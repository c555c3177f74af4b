"""Two hosts played by two network namespaces joined by a veth pair (created and removed
here, as root; nothing leaves them): the router and the plant's side on 10.77.0.1, the
rest of the rig on 10.77.0.2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from hil.harness.session import dump_toml, entry_point

pytestmark = [pytest.mark.process, pytest.mark.root]

ROOT = Path(__file__).resolve().parents[2]
PEER = Path(__file__).with_name("zenoh_peer.py")
ROUTER_IP, CLIENT_IP = "10.77.0.1", "10.77.0.2"


def _ip(*args):
    subprocess.run(["ip", *args], check=True, capture_output=True)


@pytest.fixture
def two_hosts():
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    tag = uuid.uuid4().hex[:6]
    a, b = f"ssA{tag}", f"ssB{tag}"
    _ip("netns", "add", a)
    _ip("netns", "add", b)
    try:
        _ip("link", "add", f"va{tag}", "type", "veth", "peer", "name", f"vb{tag}")
        for ns, dev, address in ((a, f"va{tag}", ROUTER_IP), (b, f"vb{tag}", CLIENT_IP)):
            _ip("link", "set", dev, "netns", ns)
            _ip("-n", ns, "addr", "add", f"{address}/24", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield a, b
    finally:
        for ns in (a, b):
            subprocess.run(["ip", "netns", "del", ns], check=False, capture_output=True)


def _in(ns, command, **kw):
    env = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        ["ip", "netns", "exec", ns, *command], env=env, text=True, cwd=ROOT, **kw
    )


def _wait_line(process, wanted, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if line.strip() == wanted:
            return
        if not line and process.poll() is not None:
            raise AssertionError(f"exited before {wanted}: {process.returncode}")
    raise AssertionError(f"no {wanted} within {timeout} s")


def test_across_hosts_only_certified_peers_connect_and_only_the_controller_commands(
    two_hosts, tmp_path
):
    host_a, host_b = two_hosts
    pki = tmp_path / "pki"
    subprocess.run(
        ["bash", str(ROOT / "deploy" / "bench-ca.sh"), str(pki), ROUTER_IP],
        check=True,
        capture_output=True,
    )
    endpoint = f"tls/{ROUTER_IP}:7447"
    tls = {
        "root_ca": str(pki / "ca.pem"),
        "certificate": str(pki / "router.pem"),
        "private_key": str(pki / "router.key"),
    }
    config = tmp_path / "router.toml"
    config.write_text(
        dump_toml(
            {
                "zenoh": {
                    "mode": "router",
                    "listen": [endpoint],
                    "connect": [],
                    "allow_remote": True,
                    "tls": tls,
                }
            }
        )
    )
    pipe = {"stdout": subprocess.PIPE, "stderr": subprocess.DEVNULL}
    router = _in(host_a, [*entry_point("stickslip-router"), "--config", str(config)], **pipe)
    plant = None
    try:
        _wait_line(router, "READY")
        plant = _in(
            host_a, [sys.executable, str(PEER), "subscribe", endpoint, str(pki), "plant"], **pipe
        )
        _wait_line(plant, "SUBSCRIBED")
        attack = _in(host_b, [sys.executable, str(PEER), "attack", endpoint, str(pki)], **pipe)
        out, _ = attack.communicate(timeout=60)
        result = json.loads(out.strip().splitlines()[-1])
        time.sleep(0.5)
    finally:
        for process in (plant, router):
            if process is not None:
                process.terminate()
        received = plant.communicate(timeout=10)[0] if plant is not None else ""
        router.communicate(timeout=10)
    payloads = [bytes.fromhex(x).decode() for x in received.split() if x != "SUBSCRIBED"]
    assert payloads == ["controller"] * 20  # the HMI's 20 puts never reached the plant
    assert result["no_certificate"] == "refused"
    assert result["plain_tcp"] == "refused"
