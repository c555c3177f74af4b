"""The rig's shape: a router enforcing access control, every service its client over
mutual TLS.  The closed loop runs through it; a peer with no certificate cannot connect;
a read-only identity cannot put on the command key."""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import pytest
from attacked_run import held_lease, operator_record, status_showing

from hil.harness.session import HilSession
from hil.scenarios.scenario import scenario_from_mapping
from rigkit.command_auth import read_key_file, signed_action
from rigkit.settings import SettingsError
from rigkit.transport.channel import TransportConfigError
from rigkit.transport.zenoh import TlsSettings, ZenohSession, ZenohSettings
from rigkit.wire import (
    KEY_COMMAND,
    KEY_LEASE,
    KEY_OPERATOR,
    KEY_STATUS,
    KEY_SURFACE,
    TopDriveCommand,
)

BENCH_CA = Path(__file__).resolve().parents[2] / "deploy" / "bench-ca.sh"


def _scenario():
    return scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": 12.0},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
            "loop": {"rate_hz": 100.0, "mode": "realtime"},
        },
        "tls",
    )


def _client(run, name, pki=None):
    """A client with ``name``'s certificate from ``pki`` (default: the run's CA)."""
    ca = run.layout.run_dir / "pki" / "ca.pem"
    pki = pki or ca.parent
    tls = TlsSettings(str(ca), str(pki / f"{name}.pem"), str(pki / f"{name}.key"))
    endpoint = f"tls/127.0.0.1:{run.layout.zenoh_port}"
    return ZenohSession(ZenohSettings(mode="client", connect=[endpoint], tls=tls))


def _client_without_certificate(run):
    """What an intruder's own Zenoh would try: TLS to the router, no client certificate."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", f'["tls/127.0.0.1:{run.layout.zenoh_port}"]')
    ca = run.layout.run_dir / "pki" / "ca.pem"
    conf.insert_json5("transport/link/tls", json.dumps({"root_ca_certificate": str(ca)}))
    return zenoh.open(conf)


@pytest.mark.network
@pytest.mark.process
def test_the_closed_loop_runs_through_the_router_and_only_the_controller_commands(tmp_path):
    with HilSession(_scenario(), "zenoh", tmp_path, secure=True) as run:
        time.sleep(3.0)
        hmi = _client(run, "hmi")  # read-only: it sees the rig, it cannot drive it
        seen = hmi.channel(KEY_SURFACE, publish=False, subscribe=True)
        forged = hmi.channel(KEY_COMMAND, publish=True, subscribe=False)
        for k in range(300):
            forged.send(TopDriveCommand(time.monotonic_ns(), k, 60.0, 0, 1, 1).encode())
            time.sleep(0.005)
        assert seen.recv(2.0) is not None
        seen.close()
        forged.close()
        hmi.close()
        # no certificate, or one the rig's CA did not sign: no session at all
        import zenoh

        with pytest.raises(zenoh.ZError):
            _client_without_certificate(run)
        rogue_ca = tmp_path / "rogue-pki"
        subprocess.run(["bash", str(BENCH_CA), str(rogue_ca)], check=True, capture_output=True)
        with pytest.raises(TransportConfigError, match="cannot open"):
            _client(run, "controller", pki=rogue_ca)  # the right name, the wrong CA
        time.sleep(3.0)
        summary = run.finish()
    gateway = summary["plant"]["gateway"]
    # the router dropped the HMI's commands: the gateway never even saw them
    assert sum(gateway["refused"].values()) == 0 and gateway["holder"][0] == 1
    assert summary["bit_speed_max"] < 20.0
    assert summary["stick_slip"] is False
    stats = json.loads((tmp_path / "controller_stats.json").read_text())
    assert stats["accepted"] > 1000  # the MWD samples came through the router


@pytest.mark.network
@pytest.mark.process
def test_the_router_names_the_identity_behind_a_refused_put_and_an_impersonation(tmp_path):
    """On the rig's shape an HMI puts a command (the router drops it) and a second holder
    of a controller certificate, without the writer's key, sends commands as the holder's
    (writer, epoch): the gateway refuses them, and the router's log names both sessions'
    certificates, the genuine holder's and the impersonator's."""
    with HilSession(_scenario(), "zenoh", tmp_path, secure=True) as run:
        hmi, rogue = _client(run, "hmi"), _client(run, "controller")
        heard = rogue.channel(KEY_LEASE, publish=False, subscribe=True)
        lease = held_lease(heard, timeout_s=15.0)
        hmi.channel(KEY_COMMAND, subscribe=False).send(
            TopDriveCommand(time.monotonic_ns(), 1, 60.0, 0, 1, 1).encode()
        )
        forger = rogue.channel(KEY_COMMAND, subscribe=False)
        for k in range(200):
            forged = TopDriveCommand(time.monotonic_ns(), 10**9 + k, 40.0, 0, 1, lease.epoch)
            forger.send(forged.encode())
            time.sleep(0.005)
        hmi_zid, rogue_zid = (str(c.session.info.zid())[:8] for c in (hmi, rogue))
        time.sleep(0.5)
        for client in (hmi, rogue):
            client.close()
        summary = run.finish()
    gateway = summary["plant"]["gateway"]
    assert gateway["refused"]["bad_signature"] > 150 and gateway["holder"] == [1, lease.epoch]
    log = (tmp_path / "router.log").read_text()
    assert f"session {hmi_zid} is hmi" in log and f"session {rogue_zid} is controller" in log
    assert f"refused: hmi (session {hmi_zid}) may not Put (ingress) on {KEY_COMMAND}" in log
    genuine = next(
        line.split("holds the lease; commands from ")[1]
        for line in log.splitlines()
        if f"writer 1 epoch {lease.epoch} holds the lease" in line
    )
    assert genuine.startswith("controller (session ") and rogue_zid not in genuine
    assert "two sessions put top-drive commands" in log
    refused = [line for line in log.splitlines() if "top drive refused" in line]
    assert refused and f"holder {genuine}" in refused[0]
    assert f"controller (session {rogue_zid})" in refused[0]


@pytest.mark.network
@pytest.mark.process
def test_only_the_hmi_identity_commands_the_operator_model_over_the_router(tmp_path):
    with HilSession(_scenario(), "zenoh", tmp_path, secure=True) as run:
        time.sleep(3.0)
        hmi, plant = _client(run, "hmi"), _client(run, "plant")
        status = hmi.channel(KEY_STATUS, publish=False, subscribe=True)
        ours = hmi.channel(KEY_OPERATOR, publish=True, subscribe=False)
        theirs = plant.channel(KEY_OPERATOR, publish=True, subscribe=False)
        time.sleep(0.5)
        theirs.send(json.dumps({"setpoint": 9.0}).encode())  # the router drops it
        theirs.send(json.dumps({"engage": False}).encode())
        key = read_key_file(run.layout.run_dir / "writer.key", "hmi")  # the bench HMI's
        ours.send(signed_action({"setpoint": 6.0}, "bench", "driller", key))
        ours.send(b"{not json")  # reaches the controller: refused there, counted
        shown = status_showing(status, 6.0)
        for channel in (status, ours, theirs):
            channel.close()
        hmi.close()
        plant.close()
        time.sleep(1.0)
        run.finish()
    operator, log = operator_record(tmp_path, shown)
    assert operator["taken"] == 1 and operator["refused"] == 1  # the malformed
    assert "operator (zenoh:driller@bench): setpoint 6 rad/s" in log
    assert "refused a malformed action" in log
    assert "setpoint 9" not in log and "hand back" not in log


def test_remote_endpoints_need_mutual_tls_and_no_wildcard(tmp_path):
    with pytest.raises(SettingsError, match="only loopback"):
        ZenohSettings(connect=["tcp/10.77.0.1:7447"])
    with pytest.raises(SettingsError, match="beyond loopback only tls"):
        ZenohSettings(connect=["tcp/10.77.0.1:7447"], allow_remote=True)
    with pytest.raises(SettingsError, match=r"needs \[zenoh\.tls\]"):
        ZenohSettings(connect=["tls/10.77.0.1:7447"], allow_remote=True)
    with pytest.raises(SettingsError, match="wildcard"):
        ZenohSettings(listen=["tcp/0.0.0.0:7447"], allow_remote=True)
    with pytest.raises(SettingsError, match="go together"):
        TlsSettings(root_ca=str(tmp_path / "ca.pem"))
