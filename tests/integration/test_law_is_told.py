"""A controller knows only what a rig would tell it: at every entry point the law is built
on its own estimate of the well, and a change of the plant never reaches it."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import stickslip as ss
from hil.harness.session import RunLayout, service_configs
from hil.scenarios.scenario import engagement, load_scenario
from hil.studies.compare import Job, job_scenario
from hil.studies.compare_cases import CASES
from hil.studies.montecarlo import MonteCarloSpec
from hil.studies.stick_slip_map import cell_scenario
from rigkit.settings import SettingsError
from rigkit.well import default_well, load_well, well_toml

NOMINAL = default_well()
PLANT = NOMINAL.with_changes(
    length_m=1.3 * NOMINAL.length_m, mu_static=0.6, mu_coulomb=0.3, weight_on_bit_n=1.2e5
)


def _told(scenario):
    return scenario.law().context.well


def test_compare_tells_every_case_only_its_estimate():
    for case in CASES:
        setup = CASES[case](NOMINAL)
        for law in ("product", "softspeed"):
            scenario = job_scenario(NOMINAL, Job(law, 5.0, case))
            assert scenario.well == setup.plant_well
            assert _told(scenario) == setup.law_well, (case, law)
    # the plant's friction changes, the law keeps the nominal friction
    flat = job_scenario(NOMINAL, Job("product", 5.0, "fric_flat"))
    assert flat.well.mu_static != NOMINAL.mu_static and _told(flat) == NOMINAL


def test_a_map_cell_and_a_monte_carlo_sample_change_the_plant_only():
    spec = {"controller": "product", "duration_s": 10.0, "omega0": 10.0}
    cell = cell_scenario(NOMINAL, spec, {"mu_static": 0.6, "wob": 1.2e5})
    assert cell.well.mu_static == 0.6 and cell.well.weight_on_bit_n == 1.2e5
    assert _told(cell) == NOMINAL
    draws = MonteCarloSpec("product", 10.0, 3).draws(NOMINAL)
    for draw in draws:
        sample = cell_scenario(NOMINAL, {**spec, "setpoint": 5.0}, draw)
        assert sample.well != NOMINAL and _told(sample) == NOMINAL


def test_a_scenario_tells_the_law_its_own_well_whole(tmp_path):
    (tmp_path / "plant.toml").write_text(well_toml(PLANT))
    (tmp_path / "estimate.toml").write_text(well_toml(NOMINAL))
    path = tmp_path / "s.toml"
    path.write_text(
        '[scenario]\nwell = "plant.toml"\nduration_s = 5.0\n'
        '[law]\nmode = "product"\nsetpoint = 5.0\nwell = "estimate.toml"\n'
    )
    scenario = load_scenario(path)
    assert scenario.well == load_well(tmp_path / "plant.toml")
    told = scenario.law()
    assert told.context.well == NOMINAL  # friction, WOB, BHA: all the estimate's
    assert told.context.delay == pytest.approx(NOMINAL.constants().tau)
    wells = scenario.described_wells()
    assert wells["law_well"]["path"].endswith("estimate.toml")
    assert wells["law_well"]["tau"] == pytest.approx(NOMINAL.constants().tau)
    assert wells["well"]["tau"] == pytest.approx(PLANT.constants().tau)


def test_the_services_get_the_estimate_and_the_plant_its_own(tmp_path):
    scenario = engagement(10.0, "product", setpoint=5.0, well=PLANT, law_well=NOMINAL)
    layout = RunLayout(tmp_path, 7447, 7448, 7449, "r", 0)
    plant, controller = service_configs(scenario, "zenoh", layout, None)
    plant_file, law_file = plant["scenario"].get("well", ""), controller["law"].get("well", "")
    assert (load_well(plant_file) if plant_file else default_well()) == PLANT
    assert (load_well(law_file) if law_file else default_well()) == NOMINAL


def test_the_python_api_builds_the_law_on_the_estimate():
    scenario = ss.engagement(10.0, "product", setpoint=5.0, well=PLANT, law_well=NOMINAL)
    assert _told(scenario) == NOMINAL
    other = scenario.with_wells(well=PLANT.with_changes(weight_on_bit_n=2e5))
    assert _told(other) == NOMINAL


@pytest.mark.process
def test_simulate_says_which_well_the_law_was_told(tmp_path):
    (tmp_path / "plant.toml").write_text(well_toml(PLANT))
    (tmp_path / "estimate.toml").write_text(well_toml(NOMINAL))
    common = [sys.executable, "-m", "hil.cli", "simulate", "--controller", "product"]
    common += ["--omega0", "10", "--setpoint", "5", "--duration", "5"]
    runs = {}
    for name, extra in {
        "estimate": ["--law-well", str(tmp_path / "estimate.toml")],
        "own": [],
    }.items():
        done = subprocess.run(
            [*common, "--well", str(tmp_path / "plant.toml"), *extra],
            capture_output=True,
            text=True,
        )
        assert done.returncode == 0, done.stderr
        runs[name] = json.loads(done.stdout)
    told = runs["estimate"]["law_well"]
    assert told["path"].endswith("estimate.toml")
    assert told["tau"] == pytest.approx(NOMINAL.constants().tau)
    assert told["impedance"] == pytest.approx(NOMINAL.constants().impedance)
    own = runs["own"]["law_well"]  # no estimate given: the run says it was the plant's
    assert own["path"].endswith("plant.toml")
    assert own["tau"] == pytest.approx(PLANT.constants().tau)


def test_an_estimate_too_far_from_the_plant_is_refused_naming_the_field():
    far = NOMINAL.with_changes(length_m=3000.0)  # tau 2.56 times the plant's
    with pytest.raises(SettingsError, match=r"law\.well: the law's delay estimate 0\.95"):
        engagement(10.0, "product", setpoint=5.0, well=NOMINAL, law_well=far)
    near = NOMINAL.with_changes(length_m=1.5 * NOMINAL.length_m)
    assert _told(engagement(10.0, "product", setpoint=5.0, well=NOMINAL, law_well=near)) == near
