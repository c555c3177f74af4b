"""Live operator input fuzzed through the Zenoh operator key's JSON and the status board,
as the HMIs send it (any JSON: wrong types, unknown keys, out of range, non-finite,
bursts within one period, racing an engage), signed by the HMI's key or not signed at all:
nothing raises, every refusal is an event, and every command stays finite, inside the
limiter's range and within its rate."""

from __future__ import annotations

import json
import time

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.hmi.board import StatusBoard
from controller.hmi.zenoh_operator import ZenohOperator
from controller.operator import OperatorSettings
from controller.safety import SafetySettings
from hil.engines.virtual_loop import run_virtual
from hil.scenarios.scenario import load_scenario
from rigkit.command_auth import ActionGate, WriterKeys, signed_action
from rigkit.transport.channel import InMemoryChannel

KEY = bytes(range(32))  # the bench HMI's key

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(0.0, 120.0),
    st.text(max_size=8),
    st.sampled_from(["product", "paper", "stiff", "all", "stick_slip"]),
)
KEYS = st.sampled_from(["setpoint", "engage", "law", "acknowledge", "at_s", "throttle"])
SIGNED = st.builds(
    lambda action, k: signed_action(action, "bench", "fuzz", KEY, time.time_ns() + k),
    st.one_of(st.dictionaries(KEYS, SCALARS, max_size=3), st.lists(SCALARS, max_size=3)),
    st.integers(0, 10**9),
)
PAYLOADS = st.one_of(
    SIGNED,
    SIGNED,  # twice as likely: most of what an HMI sends is signed
    st.dictionaries(KEYS, SCALARS, max_size=3).map(lambda v: json.dumps(v).encode()),
    SCALARS.map(lambda v: json.dumps(v).encode()),
)
GARBAGE = st.binary(max_size=64)


@settings(max_examples=6, deadline=None)
@given(
    st.lists(st.tuples(st.integers(1, 1400), st.one_of(PAYLOADS, GARBAGE)), min_size=1, max_size=40)
)
def test_any_live_input_keeps_the_command_within_its_limits(sends):
    by_tick: dict[int, list[bytes]] = {}
    for tick, payload in sends:
        by_tick.setdefault(tick, []).append(payload)
    actions: InMemoryChannel[bytes] = InMemoryChannel()
    status: InMemoryChannel[bytes] = InMemoryChannel()
    said: list[str] = []
    zenoh_operator: list[ZenohOperator] = []

    def hmi(t_ns, inbox):
        if not zenoh_operator:
            board = StatusBoard(inbox, OperatorSettings(laws=["paper"]), "product")
            gate = ActionGate(WriterKeys({"bench": KEY}))
            zenoh_operator.append(ZenohOperator(actions, status, board, gate))
        for payload in by_tick.get(t_ns // 10**7, []):
            actions.send(payload)
        said.extend(zenoh_operator[0].poll())

    run = run_virtual(
        load_scenario("demo"),
        "can",
        {"scenario": {"duration_s": 15.0}},
        operator=hmi,
    )
    command = run.ticks[:, 1]
    safety = SafetySettings()
    assert np.all(np.isfinite(command))
    assert np.all((command >= safety.min_speed) & (command <= safety.max_speed))
    assert np.max(np.abs(np.diff(command))) <= safety.max_acceleration * 0.01 + 1e-9
    op = zenoh_operator[0]
    assert said == []  # the loop says them, as every interface's
    refusals = [
        text
        for _, text in run.events
        if text.startswith(("operator (zenoh): refused", "operator (zenoh:fuzz@bench): refused"))
    ]
    # every refusal said once and counted: the interface's own, then the loop's
    assert len(refusals) >= op.malformed + op.refused
    assert run.controller.stats()["operator"]["refused"] == len(refusals)
