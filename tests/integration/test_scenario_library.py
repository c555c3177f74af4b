"""Every built-in scenario: listed with a line saying what it shows, run offline (the
controller's own runtime in virtual time), and found to do what its ``[expect]`` table
says (the HIL library test reads the same table)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import main
from hil.scenarios.library import builtin_scenarios, scenario_catalogue
from hil.scenarios.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
WALL_CLOCK = {"realtime_demo"}  # run in the HIL tests, on the wall clock


def test_every_builtin_scenario_is_listed_with_what_it_shows(capsys):
    assert main(["hil", "scenarios"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(builtin_scenarios())
    for (name, text), line in zip(scenario_catalogue(), lines, strict=True):
        assert line.split()[0] == name
        assert len(text) > 20 and text in line


def test_every_builtin_scenario_promises_what_it_shows():
    for name in builtin_scenarios():
        expect = load_scenario(name).expect
        promised = expect != type(expect)()
        assert promised or name in WALL_CLOCK, f"{name}: no [expect] table"


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(builtin_scenarios()) - WALL_CLOCK))
def test_a_builtin_scenario_does_what_it_says_offline(name, library_run):
    assert load_scenario(name).expect.failures(library_run(name).summary) == []


def test_a_relative_well_is_read_beside_the_scenario(tmp_path):
    (tmp_path / "wells").mkdir()
    text = (REPO / "rigkit" / "default_well.toml").read_text()
    (tmp_path / "wells" / "long.toml").write_text(text.replace("1172.0", "2344.0"))
    (tmp_path / "mine.toml").write_text(
        '[scenario]\nomega0 = 10.0\nwell = "wells/long.toml"\n[law]\nsetpoint = 8.0\n'
    )
    scenario = load_scenario(str(tmp_path / "mine.toml"))
    config = scenario.controller
    # tau = L sqrt(I / (G J)) of the doubled string
    assert config.law.tau == pytest.approx(2344.0 * (0.095 / (79.3e9 * 1.19e-5)) ** 0.5)


def test_a_scenario_named_from_its_own_folder_names_its_well_absolutely(tmp_path, monkeypatch):
    """``--scenario myscenario.toml`` in the scenario's folder, as the README runs it: the
    services, which run in the run folder, get a well path that holds from anywhere."""
    (tmp_path / "mywell.toml").write_text((REPO / "rigkit" / "default_well.toml").read_text())
    (tmp_path / "myscenario.toml").write_text('[scenario]\nwell = "mywell.toml"\n')
    monkeypatch.chdir(tmp_path)
    named = load_scenario("myscenario.toml").plant_tables["scenario"]["well"]
    assert named == str(tmp_path / "mywell.toml")
