"""A run that cannot start fails at once, with the line that says why, and leaves no run
folder: a tuning the law refuses is caught before any service starts; a service that
refuses its config at start ends the wait for READY as soon as it exits."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from hil.harness.session import HarnessError, run_hil
from hil.scenarios.scenario import engagement

pytestmark = [pytest.mark.process]


def test_a_service_refusing_the_tuning_ends_the_wait_with_the_bound(tmp_path):
    scenario = engagement(10.0, "product", setpoint=5.0, duration_s=5.0)
    overrides = {"controller": {"law.product": {"bandwidth": 5.0}}}
    with pytest.raises(HarnessError, match=r"law\.product\.bandwidth: 5 rad/s is above"):
        run_hil(scenario, "zenoh", tmp_path / "run", overrides=overrides)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("service", ["controller", "plant"])
def test_a_service_that_refuses_its_config_ends_the_wait_at_once(tmp_path, service):
    scenario = engagement(10.0, "product", setpoint=5.0, duration_s=5.0)
    section = "law" if service == "controller" else "scenario"
    key = "setpoint" if service == "controller" else "omega0"
    overrides = {service: {section: {key: -1.0}}}
    started = time.monotonic()
    with pytest.raises(HarnessError) as failure:
        run_hil(scenario, "zenoh", tmp_path / "run", overrides=overrides)
    assert time.monotonic() - started < 30.0  # not the 60 s READY timeout
    message = str(failure.value)
    assert f"{service} exited with 2 before READY" in message
    assert f"{section}.{key}" in message
    assert not (tmp_path / "run").exists()


def test_an_existing_folder_keeps_only_what_was_there(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    scenario = engagement(10.0, "product", setpoint=5.0, duration_s=5.0)
    with pytest.raises(HarnessError):
        run_hil(scenario, "zenoh", tmp_path, overrides={"plant": {"scenario": {"omega0": -1.0}}})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_the_cli_says_the_refused_tuning_in_one_line_and_exits_2(tmp_path):
    scenario = tmp_path / "fast.toml"
    scenario.write_text(
        "[scenario]\nduration_s = 5.0\n[law]\nmode = 'product'\nsetpoint = 5.0\n"
        "[law.product]\nbandwidth = 5.0\n"
    )
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "hil.cli",
            "hil",
            "run",
            "--scenario",
            str(scenario),
            "--out",
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2, done.stderr
    assert "law.product.bandwidth" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()
