"""Operator actions on Zenoh need the HMI's key on a bench too: a process that reaches the
controller's Zenoh port on loopback, with no certificate and no router, cannot change the
setpoint or hand the drive back; the HMI's signed action is taken, naming its user."""

from __future__ import annotations

import json
import time

import pytest
from attacked_run import attacked_scenario, operator_record, status_showing

from hil.harness.session import HilSession
from rigkit.command_auth import read_key_file, signed_action
from rigkit.transport.zenoh import ZenohSession, ZenohSettings
from rigkit.wire import KEY_OPERATOR, KEY_STATUS

pytestmark = [pytest.mark.network, pytest.mark.process]


def test_an_unsigned_or_forged_action_is_refused_and_the_hmis_own_taken(tmp_path):
    with HilSession(attacked_scenario("operator-access", 14.0), "zenoh", tmp_path) as run:
        port = run.layout.controller_zenoh_port
        session = ZenohSession(ZenohSettings(connect=[f"tcp/127.0.0.1:{port}"]))
        status = session.channel(KEY_STATUS, publish=False, subscribe=True)
        actions = session.channel(KEY_OPERATOR, publish=True, subscribe=False)
        run.wait_run_time(4.0)
        key = read_key_file(run.layout.run_dir / "writer.key", "hmi")
        actions.send(json.dumps({"setpoint": 9.0}).encode())  # the old, unsigned shape
        actions.send(json.dumps({"engage": False}).encode())
        actions.send(signed_action({"engage": False}, "bench", "intruder", bytes(32)))
        genuine = signed_action({"setpoint": 6.0}, "bench", "driller", key)
        actions.send(genuine)
        time.sleep(0.2)
        actions.send(genuine)  # replayed off the wire
        shown = status_showing(status, 6.0)
        for channel in (status, actions):
            channel.close()
        session.close()
        time.sleep(1.0)
        run.finish()
    operator, log = operator_record(tmp_path, shown)
    assert operator["taken"] == 1 and operator["refused"] == 4
    assert "operator (zenoh:driller@bench): setpoint 6 rad/s" in log
    assert log.count("refused an unauthenticated action: not a signed action") == 2
    assert "refused an unauthenticated action: a bad signature for HMI 'bench'" in log
    assert "refused an unauthenticated action: a replay" in log
    assert "setpoint 9" not in log and "hand back" not in log
