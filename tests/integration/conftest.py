"""Fixtures: one offline run of each library scenario, shared by every test that reads it;
an HMI thread on loopback around a status board the test posts to by hand."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from controller.hmi.board import StatusBoard
from controller.hmi.settings import HmiSettings
from controller.hmi.thread import HmiThread
from controller.hmi.users import hash_password
from controller.operator import OperatorInbox, OperatorSettings
from hil.engines.virtual_loop import VirtualRun, run_virtual
from hil.harness.session import free_port
from hil.scenarios.scenario import load_scenario

PASSWORDS = {"driller": "drill-on", "visitor": "look-only"}
_LIBRARY_RUNS: dict[str, VirtualRun] = {}


@pytest.fixture(scope="session")
def library_run() -> Any:
    """``library_run(name)``: the library scenario's offline run (its own transport), made
    once per test process and read by every test that asks for it (read only)."""

    def run(name: str) -> VirtualRun:
        if name not in _LIBRARY_RUNS:
            _LIBRARY_RUNS[name] = run_virtual(load_scenario(name))
        return _LIBRARY_RUNS[name]

    return run


def users_file(folder: Path) -> Path:
    path = folder / "users.toml"
    path.write_text(
        "".join(
            f'[[user]]\nname = "{name}"\nrole = "{role}"\n'
            f'password = "{hash_password(PASSWORDS[name], iterations=1000)}"\n'
            for name, role in (("driller", "operator"), ("visitor", "viewer"))
        )
    )
    return path


def status(**changes: Any) -> dict[str, Any]:
    """A status as the loop posts it (SI units), with ``changes``."""
    base: dict[str, Any] = {
        "t_s": 12.5,
        "state": "active",
        "state_reason": "feedback",
        "engaged": True,
        "law": "product",
        "laws": ["paper", "product"],
        "setpoint_request": 8.0,
        "setpoint_applied": 7.5,
        "setpoint_range": [0.5, 100.0],
        "bit_speed": 7.25,
        "bit_speed_source": "mwd",
        "top_drive_speed": 10.0,
        "top_drive_command": 10.5,
        "command_source": "feedback",
        "ssi": 0.125,
        "stick_fraction": 0.0,
        "mwd_age_s": 0.02,
        "surface_age_s": 0.01,
        "clock_offset_s": 1.5,
        "alarms": [],
        "alarms_active": 0,
        "operator": {"last_event": "", "taken": 0, "refused": 0},
    }
    base.update(changes)
    return base


@dataclass
class Bench:
    board: StatusBoard
    inbox: OperatorInbox
    settings: HmiSettings
    opcua_url: str
    web_url: str


@contextlib.contextmanager
def hmi_bench(folder: Path, **settings: Any) -> Iterator[Bench]:
    inbox = OperatorInbox()
    board = StatusBoard(inbox, OperatorSettings(laws=["paper"]), "product")
    board.post(status())
    opcua_port, web_port = free_port(), free_port()
    config = HmiSettings(
        **{
            "opcua": True,
            "web": True,
            "opcua_endpoint": f"opc.tcp://127.0.0.1:{opcua_port}/stickslip/",
            "web_port": web_port,
            "users_file": str(users_file(folder)),
            **settings,
        }
    )
    thread = HmiThread(config, board, rate_hz=20.0).start()
    try:
        yield Bench(board, inbox, config, config.opcua_endpoint, f"http://127.0.0.1:{web_port}")
    finally:
        thread.stop()


@pytest.fixture
def bench(tmp_path: Path) -> Iterator[Bench]:
    with hmi_bench(tmp_path) as b:
        yield b


@pytest.fixture
def make_status() -> Any:
    return status
