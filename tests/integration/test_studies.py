"""Stick-slip maps and Monte Carlo studies: the map.json contract, what the cells say
against known behaviour of the paper's well, resuming, refusals, and the Wilson interval."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from hil.cli import main
from hil.studies import study as study_module
from hil.studies.montecarlo import MonteCarloSpec, wilson_interval
from hil.studies.stick_slip_map import MapSpec, run_cell
from hil.studies.study import StudyStore, first_difference, run_study
from hil.units import RPM_PER_RAD_S
from rigkit.well import default_well

NOMINAL_WOB = 97347.0  # N, the paper's table


def run_map(tmp_path, *flags, name="map"):
    out = tmp_path / name
    status = main(["map", *flags, "--out", str(out)])
    return status, out


def test_map_contract_and_the_open_loop_of_the_paper_well(tmp_path, capsys):
    # the open loop (top drive held at omega0) of the default well: stick-slip at 10 rad/s
    # (about half the time stuck), none at 30 (issue 10's measurements); a tenth of the
    # weight on bit leaves too little friction to stick at either
    status, out = run_map(
        tmp_path,
        "--controller", "none",
        "--omega0", "10:30:2",
        "--wob", f"{0.1 * NOMINAL_WOB}:{NOMINAL_WOB}:2",
        "--duration", "40",
        "--workers", "1",
    )  # fmt: skip
    assert status == 0
    document = json.loads((out / "map.json").read_text())
    assert document["axes"] == {"omega0": [10.0, 30.0], "wob": [0.1 * NOMINAL_WOB, NOMINAL_WOB]}
    assert document["units"] == {"omega0": "rad/s", "wob": "N"}
    cells = {(c["omega0"], c["wob"]): c for c in document["cells"]}
    assert len(cells) == 4
    for cell in document["cells"]:
        for key in ("stick_fraction", "ssi", "bit_speed_mean", "bit_speed_error"):
            assert key in cell
    stuck = cells[(10.0, NOMINAL_WOB)]
    assert 0.3 < stuck["stick_fraction"] < 0.7
    assert stuck["stick_slip"] is True
    for key in [(30.0, NOMINAL_WOB), (10.0, 0.1 * NOMINAL_WOB), (30.0, 0.1 * NOMINAL_WOB)]:
        assert cells[key]["stick_fraction"] == 0.0
    # an open loop that settles approaches the top drive's speed from below (the string
    # still winds up to carry the bit's torque)
    light = cells[(10.0, 0.1 * NOMINAL_WOB)]
    assert 9.5 < light["bit_speed_mean"] < 10.0
    assert light["bit_speed_error"] == pytest.approx(light["bit_speed_mean"] / 10.0 - 1.0)
    for name in ("stick_fraction", "ssi", "bit_speed_error"):
        assert (out / f"map_{name}.png").stat().st_size > 10_000
    import pandas as pd

    table = pd.read_parquet(out / "map.parquet")
    assert len(table) == 4 and set(table["omega0"]) == {10.0, 30.0}


def test_field_units_read_rpm_and_klbf(tmp_path):
    status, out = run_map(
        tmp_path,
        "--controller", "none",
        "--omega0", "95.5:95.5:1",
        "--wob", "21.88:21.88:1",
        "--units", "field",
        "--duration", "4",
    )  # fmt: skip
    assert status == 0
    document = json.loads((out / "map.json").read_text())
    assert document["axes"]["omega0"][0] == pytest.approx(95.5 / RPM_PER_RAD_S)
    assert document["axes"]["omega0"][0] == pytest.approx(10.0, rel=1e-3)
    assert document["axes"]["wob"][0] == pytest.approx(21.88 * 4448.2216152605)


def test_a_third_axis_changes_the_plant(tmp_path):
    status, out = run_map(
        tmp_path,
        "--controller", "none",
        "--omega0", "10", "--wob", f"{NOMINAL_WOB}",
        "--param", "mu_static=0.5:0.8:2",
        "--duration", "40",
    )  # fmt: skip
    assert status == 0
    cells = json.loads((out / "map.json").read_text())["cells"]
    by_mu = {c["mu_static"]: c for c in cells}
    # static friction equal to the Coulomb level (mu_static = mu_coulomb = 0.5) has no
    # Stribeck weakening: nothing drives stick-slip
    assert by_mu[0.5]["stick_fraction"] == 0.0
    assert by_mu[0.8]["stick_slip"] is True


def test_a_study_resumes_running_only_the_missing_cells(tmp_path, monkeypatch, well):
    spec = MapSpec(controller="none", axes={"omega0": [8.0, 12.0, 16.0], "wob": [NOMINAL_WOB]},
                   duration_s=5.0)  # fmt: skip
    jobs = [{"spec": spec.as_dict(), "cell": c} for c in spec.cells()]
    store = StudyStore(tmp_path / "s", "map", spec.as_dict())
    first = run_study(store, jobs, run_cell, well, workers=1, progress=False)
    lines = (tmp_path / "s" / "cells.jsonl").read_text().splitlines()
    assert len(lines) == 3
    # a crash after the first cell, with a torn second line
    (tmp_path / "s" / "cells.jsonl").write_text(lines[0] + "\n" + lines[1][:10] + "\n")
    ran = []

    def counting(well, job):
        ran.append(job["cell"]["omega0"])
        return run_cell(well, job)

    monkeypatch.setattr(study_module, "BATCH_CELLS", 1)
    again = run_study(store, jobs, counting, well, workers=1, progress=False)
    assert sorted(ran) == [12.0, 16.0]
    assert again == first


def test_a_folder_of_another_study_or_version_is_refused_untouched(tmp_path, capsys):
    args = ["--controller", "none", "--omega0", "10:12:2", "--wob", "97347", "--duration", "3"]
    status, out = run_map(tmp_path, *args)
    assert status == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    status, _ = run_map(tmp_path, *args[:-1], "4")
    assert status == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "another study" in err
    assert "its spec.duration_s differs: 3.0 here, 4.0 asked" in err  # the field, named
    manifest = json.loads((out / "study.json").read_text())
    manifest["version"] = "0.0.1"
    (out / "study.json").write_text(json.dumps(manifest))
    before["study.json"] = (out / "study.json").read_bytes()
    status, _ = run_map(tmp_path, *args)
    assert status == 2
    assert 'its version differs: "0.0.1" here' in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    assert main(["map", *args, "--out", str(tmp_path / "busy")]) == 2
    assert (tmp_path / "busy" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--omega0", "5:3:x"], "--omega0"),
        (["--omega0", "0:3:2"], "> 0"),
        (["--wob", "1:2:0"], "N must lie"),
        (["--param", "length=1:2:3"], "known: length_m"),
        (["--param", "mu_static=nan:1:2"], "finite"),
        (["--param", "length_m=1e9:1e9:1"], "length_m"),
        (["--controller", "none", "--tune", "k0=1"], "no tuning"),
        (["--duration", "0.1"], "--duration"),
        (["--workers", "-1"], "--workers"),
    ],
)
def test_bad_map_input_is_one_line_and_exit_2(tmp_path, capsys, flags, message):
    out = tmp_path / "bad"
    assert main(["map", *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("stickslip: error:") and err.count("\n") == 0
    assert message in err
    assert not out.exists()


@pytest.mark.slow
def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "m"
    args = ["map", "--omega0", "10", "--wob", "97347", "--out", str(out)]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unreachable" in err and err.count("\n") == 0
    assert not out.exists()


def test_wilson_interval_matches_published_values():
    # 95 % Wilson score intervals (Newcombe 1998, table I: 0/10 and 5/10... 81/263)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)


def test_montecarlo_draws_within_bounds_from_the_seed_alone(well):
    spec = MonteCarloSpec(controller="none", omega0=10.0, samples=400, seed=3)
    draws = spec.draws(well)
    assert draws == MonteCarloSpec(controller="none", omega0=10.0, samples=400, seed=3).draws(well)
    assert draws != MonteCarloSpec(controller="none", omega0=10.0, samples=400, seed=4).draws(well)
    for key in ("mu_static", "mu_coulomb", "weight_on_bit_n"):
        values = [d[key] for d in draws]
        nominal = getattr(default_well(), key)
        assert min(values) >= 0.8 * nominal and max(values) <= 1.2 * nominal
        # uniform: about a quarter of the draws in each quarter of the range
        low = sum(v < 0.9 * nominal for v in values) / len(values)
        assert 0.18 < low < 0.32


def test_montecarlo_of_the_open_loop_and_of_a_light_bit(tmp_path, capsys):
    out = tmp_path / "mc"
    status = main(["montecarlo", "--controller", "none", "--omega0", "10", "--samples", "6",
                   "--duration", "40", "--out", str(out)])  # fmt: skip
    assert status == 0
    result = json.loads((out / "montecarlo.json").read_text())
    # +-20 % on the friction and WOB of a well that stick-slips half the time at 10 rad/s
    assert result["probability_stick_slip"] == 1.0
    assert result["stick_slip_samples"] == 6 and len(result["cells"]) == 6
    low, high = result["ci95"]
    assert high == 1.0 and low == pytest.approx(wilson_interval(6, 6)[0])
    # the layout docs/studies.md gives, key for key
    docs = (Path(__file__).resolve().parents[2] / "docs" / "studies.md").read_text()
    said = docs.split("`montecarlo.json` holds", 1)[1].split("`montecarlo.parquet`", 1)[0]
    assert set(re.findall(r"`(\w+)`", said)) == set(result)
    # a bit with almost no weight never sticks, whatever the friction
    out2 = tmp_path / "mc2"
    status = main(["montecarlo", "--controller", "none", "--omega0", "10", "--samples", "4",
                   "--uncertainty", "weight_on_bit_n=5%", "--duration", "20", "--out", str(out2),
                   "--well", str(_light_well(tmp_path))])  # fmt: skip
    assert status == 0
    result = json.loads((out2 / "montecarlo.json").read_text())
    assert result["probability_stick_slip"] == 0.0
    assert result["uncertainty"] == {"weight_on_bit_n": 0.05}
    assert math.isclose(result["ci95"][1], wilson_interval(0, 4)[1])


def _light_well(tmp_path):
    from importlib.resources import files

    text = (
        files("rigkit")
        .joinpath("default_well.toml")
        .read_text()
        .replace("weight_on_bit_n = 97347.0", "weight_on_bit_n = 9734.7")
    )
    path = tmp_path / "light.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text", ["mu_static", "foo=0.1", "mu_static=1.5", "mu_static=x%"])
def test_bad_uncertainty_is_one_line_and_exit_2(tmp_path, capsys, text):
    out = tmp_path / "mc"
    assert main(["montecarlo", "--uncertainty", text, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--uncertainty" in err and err.count("\n") == 0
    assert not out.exists()


def test_the_first_field_that_differs_is_named_with_its_path():
    here = {"kind": "map", "spec": {"axes": {"omega0": [5.0, 10.0]}, "seed": 1}}
    assert first_difference(here, here) is None
    moved = {"kind": "map", "spec": {"axes": {"omega0": [5.0, 11.0]}, "seed": 2}}
    assert first_difference(here, moved) == ("spec.axes.omega0[1]", 10.0, 11.0)
    longer = {"kind": "map", "spec": {"axes": {"omega0": [5.0, 10.0, 15.0]}, "seed": 1}}
    assert first_difference(here, longer)[0] == "spec.axes.omega0"
    extra = {"kind": "map", "spec": {"axes": {"omega0": [5.0, 10.0]}, "seed": 1, "well": "w"}}
    assert first_difference(here, extra) == ("spec.well", "(absent)", "w")
    assert first_difference(here, {**here, "kind": "montecarlo"}, ("kind", "spec"))[0] == "kind"
