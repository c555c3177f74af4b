"""README's "Your own well and scenario" as a user runs it, in a scratch folder: the well
copied, its constants, the example scenario saved as written and run offline; what the
README says it is (a 6 rad/s request on mud pulse, fused) is what runs."""

from __future__ import annotations

import json
import re
import shlex
import shutil
from pathlib import Path

import pytest

from hil.cli import main

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text()


def _section() -> str:
    return README.split("## Your own well and scenario", 1)[1].split("\n## ", 1)[0]


def _commands(block: str) -> list[list[str]]:
    """The ``$S ...`` lines of a shell block, comments dropped, as argument lists."""
    lines = [line.split("  #", 1)[0].strip() for line in block.splitlines()]
    return [shlex.split(line)[1:] for line in lines if line.startswith("$S ")]


@pytest.mark.slow
def test_the_readme_own_well_and_scenario_run_as_written(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```(\w+)\n(.*?)```", _section(), re.S)
    shell = [body for kind, body in blocks if kind == "sh"]
    scenario = next(body for kind, body in blocks if kind == "toml")
    monkeypatch.chdir(tmp_path)
    assert shell[0].splitlines()[0].startswith("cp rigkit/default_well.toml mywell.toml")
    shutil.copy(ROOT / "rigkit" / "default_well.toml", "mywell.toml")
    constants = _commands(shell[0])[0]
    assert constants == ["constants", "--well", "mywell.toml"]
    assert main(constants) == 0
    assert json.loads(capsys.readouterr().out)["tau"] == pytest.approx(0.3719, abs=1e-4)
    Path("myscenario.toml").write_text(scenario)
    simulate = _commands(shell[1])[0]
    assert simulate == ["simulate", "--scenario", "myscenario.toml", "--summary", "mine.json"]
    assert main(simulate) == 0
    summary = json.loads(Path("mine.json").read_text())
    assert (summary["sensing"], summary["mwd_profile"]) == ("fused", "mud_pulse")
    assert summary["stick_slip"] is False
    assert summary["bit_speed_mean"] == pytest.approx(6.0, rel=0.01)
