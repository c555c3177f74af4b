"""Only one controller drives the top drive: an impersonator, a second controller and a
dead controller, against the real services on loopback."""

from __future__ import annotations

import copy
import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from attacked_run import held_lease

from hil.harness.session import (
    READY_TIMEOUT_S,
    HilSession,
    dump_toml,
    entry_point,
    free_port,
    start_service,
)
from hil.review.rrd import read_rrd
from hil.scenarios.scenario import scenario_from_mapping
from rigkit.command_auth import write_key_file
from rigkit.transport.zenoh import ZenohSession, ZenohSettings
from rigkit.wire import KEY_COMMAND, KEY_LEASE, TopDriveCommand

pytestmark = [pytest.mark.network, pytest.mark.process]

SAFE_SPEED = 20.0
RAMP = 4.0  # rad/s^2
LEASE_S, DEADMAN_S = 0.5, 1.0  # the deadman outlasts the lease (a config rule)


def _scenario(duration: float, gateway: dict | None = None):
    return scenario_from_mapping(
        {
            "scenario": {"omega0": 10.0, "duration_s": duration},
            "law": {"mode": "product", "setpoint": 8.0},
            "mwd": {"sample_rate_hz": 200.0, "latency_s": 0.05},
            "loop": {"rate_hz": 100.0, "mode": "realtime"},
            "gateway": {
                "lease_s": LEASE_S,
                "deadman_s": DEADMAN_S,
                "safe_speed": SAFE_SPEED,
                "safe_ramp_rad_s2": RAMP,
                **(gateway or {}),
            },
        },
        "writer",
    )


def _keys(folder: Path, *writers: int) -> dict[str, str]:
    """A key file of its own for each writer."""
    folder.mkdir()
    for writer in writers:
        write_key_file(folder / f"writer-{writer}.key")
    return {str(w): str(folder / f"writer-{w}.key") for w in writers}


def _trace_s(run: HilSession) -> float:
    """Now on the run's trace timeline."""
    return (time.monotonic_ns() - run.layout.epoch_ns) * 1e-9


def _plant_events(out: Path) -> list[tuple[float, str]]:
    contents = read_rrd(out / "plant.rrd")
    return [(t * 1e-9, text) for t, path, _, text in contents.events if path == "plant/events"]


def _start_second_controller(run: HilSession, writer: int, key_file: str):
    cfg = copy.deepcopy(run.ctl_cfg)
    d = run.layout.run_dir
    cfg["command"] = {"writer_id": writer, "key_file": key_file}
    cfg["clock"] = {"method": "one_way"}  # its probes would share the first one's ids
    cfg["zenoh"]["listen"] = [f"tcp/127.0.0.1:{free_port()}"]
    cfg["trace"].update(
        rrd_path=str(d / "controller2.rrd"), stats_path=str(d / "controller2_stats.json")
    )
    path = d / "controller2.toml"
    path.write_text(dump_toml(cfg))
    command = [*entry_point("stickslip-controller"), "--config", str(path)]
    service = start_service("controller2", command, d, run.env)
    service.wait_for_line("READY", READY_TIMEOUT_S)
    return service


def _stop_plant(run: HilSession) -> None:
    assert run.services["plant"].stop(signal.SIGTERM) == 0


def test_a_second_controller_waits_and_takes_over_only_when_the_first_is_gone(tmp_path):
    """The second writer is refused while the first lives, takes the drive a lease after
    the first is killed (before any deadman); once it dies too and nobody commands, the
    deadman ramps the drive to its safe speed.  Each signs with a key of its own."""
    keys = _keys(tmp_path / "keys", 1, 2)
    first_key = {"controller": {"command": {"key_file": keys["1"]}}}
    scenario = _scenario(16.0, {"writer_keys": keys})
    with HilSession(scenario, "zenoh", tmp_path, overrides=first_key) as run:
        time.sleep(2.0)
        second = _start_second_controller(run, writer=2, key_file=keys["2"])
        time.sleep(3.0)
        killed_at = _trace_s(run)
        run.kill("controller")  # SIGKILL: no last word
        time.sleep(2.0)
        second_killed_at = _trace_s(run)
        second.stop(signal.SIGKILL)
        time.sleep(3.0)
        _stop_plant(run)
    events = _plant_events(tmp_path)
    texts = [text for _, text in events]
    # the plant refused the second writer while the first lived, and said so once
    refused = [t for t in texts if t.startswith("command refused (lease_held) from writer 2")]
    assert len(refused) == 1
    # the second one said so too
    log = (tmp_path / "controller2.log").read_text()
    assert "standby: the top drive is held by writer 1" in log
    # the first one's death: the takeover after lease_s, no deadman before it
    ((t_take, take),) = [(t, x) for t, x in events if "taken from 1" in x]
    assert take.startswith("writer 2 epoch") and t_take - killed_at >= LEASE_S - 0.02
    assert "commanding again" in log
    # the second one's death: the deadman after deadman_s, then the ramp to the safe speed
    ((t_dead, _),) = [(t, x) for t, x in events if x.startswith("deadman:")]
    assert second_killed_at < t_dead <= second_killed_at + DEADMAN_S + 0.1
    assert t_dead > t_take
    t, speed = read_rrd(tmp_path / "plant.rrd").series["plant/command"]
    t = t * 1e-9
    ramp = (t > t_dead + 0.05) & (t < t_dead + 1.5)
    slope = np.polyfit(t[ramp], speed[ramp], 1)[0]
    assert abs(slope) == pytest.approx(RAMP, rel=0.05)


def test_an_impersonator_with_the_holders_id_and_epoch_is_refused(tmp_path):
    """The security review's takeover: a peer reads the holder's (writer, epoch) off the
    lease key, sends one frame with seq 2^64 - 1 and then 40 rad/s with growing seqs for
    3 s.  Without the writer's key every frame is refused as a bad signature, the genuine
    controller keeps the drive and its commands are still applied after the attack."""
    with HilSession(_scenario(14.0), "zenoh", tmp_path) as run:
        session = ZenohSession(ZenohSettings(connect=[f"tcp/127.0.0.1:{run.layout.zenoh_port}"]))
        heard = session.channel(KEY_LEASE, publish=False, subscribe=True)
        forger = session.channel(KEY_COMMAND, subscribe=False)
        lease = held_lease(heard, timeout_s=15.0)
        forger.send(TopDriveCommand(0, 2**64 - 1, 40.0, 0, lease.writer, lease.epoch).encode())
        sent, seq = 1, 10**9
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            forged = TopDriveCommand(time.monotonic_ns(), seq, 40.0, 0, lease.writer, lease.epoch)
            forger.send(forged.encode())
            sent, seq = sent + 1, seq + 1
            time.sleep(0.005)
        attack_over = _trace_s(run)
        heard.close()
        forger.close()
        session.close()
        time.sleep(2.0)
        summary = run.finish()
    gateway = summary["plant"]["gateway"]
    assert gateway["refused"]["bad_signature"] >= 0.95 * sent
    assert gateway["refused"]["replayed"] == 0 and gateway["refused"]["seq_jump"] == 0
    assert gateway["holder"] == [1, lease.epoch] and gateway["takeovers"] == 0
    assert gateway["deadman_events"] == 0
    assert summary["bit_speed_max"] < 20.0  # the open loop at 40 rad/s would reach 40
    texts = [text for _, text in _plant_events(tmp_path)]
    ours = f"writer 1 epoch {lease.epoch}"
    assert (
        texts.count(f"command refused (bad_signature) from {ours}; held by 1 epoch {lease.epoch}")
        == 1
    )
    t, command = read_rrd(tmp_path / "plant.rrd").series["plant/command"]
    assert np.nanmax(command) < 20.0 and not math.isnan(np.nanmax(command))
    assert (t * 1e-9 > attack_over + 1.0).sum() > 50  # the genuine commands go on
    log = (tmp_path / "controller.log").read_text()
    assert "the top drive has refused" in log  # the controller heard of the attack too
