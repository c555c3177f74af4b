"""``stickslip calibrate`` on synthetic logs of a known well (the paper's, spoiled with
glitches on 15 % of the bit speed, surface channels low-passed at 15 Hz before export,
WOB swinging +-20 %, two 1.5 s stalls and 1 % noise): what it recovers, what it writes,
and the bad logs it refuses."""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from hil.calibration.calibrate import CalibrationRequest, calibrate
from hil.calibration.channels import LogError
from hil.calibration.cleaning import clean
from hil.calibration.drill_log import DrillLog, load_log
from hil.calibration.log_export import write_csv, write_log
from hil.calibration.replay import run_well
from hil.calibration.string_fit import LumpedFit
from hil.calibration.synthetic import Defects, synthetic_log
from hil.cli import main
from rigkit.well import load_well, well_value

EXAMPLE = Path(str(resources.files("hil.calibration").joinpath("examples/paper_well_log.csv.gz")))
FRICTION = ("bit.mu_static", "bit.mu_coulomb", "bit.stribeck_velocity_rad_s")


@pytest.fixture(scope="module")
def example(well):
    """The shipped example log (90 s at 200 Hz of the paper's well at Omega0 = 10 rad/s)."""
    return calibrate(CalibrationRequest(EXAMPLE, well))


def _stiffness(w):
    return w.shear_modulus_pa * w.polar_moment_m4 / w.length_m


def test_the_example_log_gives_back_the_well_it_was_made_from(example, well):
    for key in FRICTION:
        assert example.identified[key] == pytest.approx(well_value(well, key), rel=0.05), key
    assert _stiffness(example.well) == pytest.approx(_stiffness(well), rel=0.10)
    assert example.well.bha_inertia_kg_m2 == pytest.approx(well.bha_inertia_kg_m2, rel=0.10)
    assert example.omega0 == pytest.approx(10.0, rel=0.01)
    assert example.string is not None and example.string.surface_lag_s == pytest.approx(
        0.015, abs=0.004
    )


def test_the_example_replay_matches_the_logs_statistics_within_two_percent(example):
    errors = example.errors
    for key in ("period_s", "peak_bit_speed_rad_s", "mean_bit_speed_rad_s"):
        assert abs(errors[key]) <= 0.02, (key, errors[key])
    assert example.verdict() == "good"


def test_the_stated_intervals_hold_the_identified_values(example):
    for key, (low, high) in example.intervals.items():
        if key != "bit.weight_on_bit_n":
            assert (
                low <= example.identified[key] * 1.02
                and example.identified[key] <= high * 1.02 + 1e-12
            ), key


def test_glitches_and_stalls_are_found_where_they_were_put(well):
    defects = Defects()
    dirty = synthetic_log(well, 10.0, 60.0, 500.0, defects, seed=5)
    spotless = synthetic_log(
        well, 10.0, 60.0, 500.0, dataclasses.replace(defects, glitch_fraction=0.0), seed=5
    )
    put = dirty["bit_speed"] != spotless["bit_speed"]
    cleaned = clean(DrillLog("x", dirty["time"], {k: v for k, v in dirty.items() if k != "time"}))
    found = cleaned.glitches["bit_speed"]
    assert put.mean() == pytest.approx(0.15, abs=0.01)
    assert (found & put).sum() >= 0.99 * put.sum()
    assert (found & ~put).sum() <= 0.03 * found.size  # bridged: near-harmless
    stalls = cleaned.stalls
    assert len([s for s in stalls if s[0] > cleaned.steady_from_s]) == len(defects.stall_starts_s)
    for start in defects.stall_starts_s:
        assert any(a <= start + 0.5 and b >= start + defects.stall_s for a, b in stalls), start


def test_the_held_out_r2_is_what_the_log_and_the_identified_law_give(example, well):
    """Recomputed from the raw log: slip samples of the held-out window outside the
    report's stalls, without the samples a glitch dipped below zero."""
    log = load_log(EXAMPLE)
    w = example.well
    lo, hi = example.holdout_window
    z = log.channels["bit_speed"]
    tob = log.channels["torque_on_bit"]
    wob = log.channels["wob"]
    keep = (log.t >= lo) & (log.t <= hi) & (z > 0.05 * np.percentile(z, 99))
    for a, b in example.cleaned.stalls:
        keep &= (log.t < a - 0.5) | (log.t > b + 2.0)
    mu = w.mu_coulomb + (w.mu_static - w.mu_coulomb) * np.exp(
        -w.stribeck_decay / w.stribeck_velocity_rad_s * z
    )
    predicted = w.bit_viscous_damping_n_m_s * z + wob * w.bit_radius_m * mu
    residual = tob[keep] - predicted[keep]
    r2 = 1 - np.sum(residual**2) / np.sum((tob[keep] - tob[keep].mean()) ** 2)
    assert example.friction is not None
    assert example.friction.r2_holdout == pytest.approx(r2, abs=0.02)


def test_the_same_log_in_three_formats_gives_the_same_well(well, tmp_path):
    log = synthetic_log(well, 10.0, 30.0, 200.0, Defects(), seed=2)
    results = []
    for name in ("log.csv", "log.mat", "log.las"):
        path = tmp_path / name
        write_csv(log, path, digits=17) if name.endswith(".csv") else write_log(log, path)
        results.append(calibrate(CalibrationRequest(path, well, refine="off")).identified)
    for other in results[1:]:
        for key, value in results[0].items():
            assert other[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_calibrate_writes_a_well_the_tools_accept_and_a_report_with_its_keys(tmp_path, well):
    out = tmp_path / "cal"
    assert main(["calibrate", str(EXAMPLE), "--out", str(out), "--refine", "off"]) == 0
    for name in (
        "well.toml",
        "report.json",
        "report.md",
        "replay.csv",
        "overlay.png",
        "loops.png",
        "periods.png",
        "friction.png",
    ):
        assert (out / name).is_file(), name
    report = json.loads((out / "report.json").read_text())
    assert {"identified", "intervals", "fit", "omega0", "log", "replay"} <= set(report)
    assert {"r2_fit", "r2_holdout", "glitch_fraction", "stalls"} <= set(report["fit"])
    assert all(set(s) == {"start_s", "end_s"} for s in report["fit"]["stalls"])
    for side in ("log", "replay"):
        assert {
            "period_s",
            "peak_bit_speed_rad_s",
            "mean_bit_speed_rad_s",
            "stick_fraction",
        } <= set(report[side])
    calibrated = load_well(out / "well.toml")
    for key, value in report["identified"].items():
        assert well_value(calibrated, key) == pytest.approx(value, rel=1e-12)
    assert load_log(out / "replay.csv").has("bit_speed")  # the replay is itself a log


def test_simulate_on_the_calibrated_well_is_the_replay_at_the_wells_wob(tmp_path, example):
    (tmp_path / "well.toml").write_text(_toml(example.well))
    csv = tmp_path / "run.csv"
    args = [
        "simulate",
        "--well",
        str(tmp_path / "well.toml"),
        "--omega0",
        repr(example.omega0),
        "--duration",
        "20",
        "--csv",
        str(csv),
    ]
    assert main(args) == 0
    run = load_log(csv)
    replay = run_well(example.well, 20.0, example.omega0)
    steps = min(run.t.size - 1, replay["time"].size)  # the CSV's first row is the engagement
    np.testing.assert_allclose(run.t[1 : steps + 1], replay["time"][:steps], rtol=1e-8)
    np.testing.assert_allclose(
        run.channels["bit_speed"][1 : steps + 1], replay["bit_speed"][:steps], rtol=1e-8, atol=1e-8
    )


def _toml(well) -> str:
    from rigkit.well import well_toml

    return well_toml(well)


def test_a_poor_fit_still_writes_its_report_with_the_verdict(tmp_path, well):
    log = synthetic_log(well, 10.0, 30.0, 200.0, Defects.none(), seed=4)
    log["torque_on_bit"] = np.random.default_rng(0).normal(8000.0, 2000.0, log["time"].size)
    path = tmp_path / "noise.csv"
    write_csv(log, path)
    out = tmp_path / "cal"
    args = ["calibrate", str(path), "--out", str(out), "--refine", "off", "--identify", *FRICTION]
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["fit"]["r2_holdout"] < 0.2
    assert report["fit"]["verdict"].startswith("poor: the held-out R^2")


@pytest.mark.parametrize(
    ("args", "status", "message"),
    [
        (["--fit-window", "10:500"], 2, "--fit-window 10:500 lies outside the log"),
        (["--holdout-window", "20:40", "--fit-window", "30:60"], 2, "overlaps the fit window"),
        (["--identify", "bit.radius_m"], 2, "--identify bit.radius_m: not a key"),
        (["--map", "bit_speed=nothere"], 2, "no such column"),
        (["--fit-window", "oops"], 2, "expected A:B"),
    ],
)
def test_bad_flags_exit_2_saying_which_and_write_no_well(tmp_path, capsys, args, status, message):
    out = tmp_path / "cal"
    assert main(["calibrate", str(EXAMPLE), "--out", str(out), *args]) == status
    assert message in capsys.readouterr().err
    assert not (out / "well.toml").exists()


def test_a_channel_missing_for_what_is_asked_exits_2(tmp_path, capsys, well):
    log = synthetic_log(well, 10.0, 20.0, 200.0, Defects.none())
    del log["surface_speed"], log["surface_torque"]
    path = tmp_path / "downhole.csv"
    write_csv(log, path)
    assert (
        main(
            [
                "calibrate",
                str(path),
                "--out",
                str(tmp_path / "o"),
                "--identify",
                "bha.inertia_kg_m2",
            ]
        )
        == 2
    )
    assert "needs the channel surface_speed, which the log lacks" in capsys.readouterr().err


def test_a_log_stuck_throughout_exits_1_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "stuck.csv"
    path.write_text(
        "t_s,bit_speed_rad_s,torque_on_bit_n_m\n"
        + "".join(f"{i * 0.01!r},0.0,5000.0\n" for i in range(600))
    )
    out = tmp_path / "cal"
    assert main(["calibrate", str(path), "--out", str(out)]) == 1
    assert "no fit possible: the bit is stuck throughout" in capsys.readouterr().err
    assert not out.exists()


def test_replay_writes_the_statistics_side_by_side(tmp_path, capsys):
    out = tmp_path / "replay"
    assert main(["replay", str(EXAMPLE), "--out", str(out), "--window", "40:89"]) == 0
    summary = json.loads((out / "replay.json").read_text())
    assert summary["wob"] == "log" and summary["drive"] == "mean"
    assert abs(summary["errors"]["period_s"]) < 0.05  # the paper's well is the example's own
    assert (out / "overlay.png").is_file() and (out / "replay.csv").is_file()


@pytest.mark.slow
def test_a_three_minute_log_at_1_khz_gives_back_its_well(well, tmp_path):
    path = tmp_path / "log.csv"
    write_csv(synthetic_log(well, 10.0, 180.0, 1000.0, Defects(), seed=0), path)
    result = calibrate(CalibrationRequest(path, well))
    for key in FRICTION:
        assert result.identified[key] == pytest.approx(well_value(well, key), rel=0.05), key
    assert _stiffness(result.well) == pytest.approx(_stiffness(well), rel=0.10)
    assert result.well.bha_inertia_kg_m2 == pytest.approx(well.bha_inertia_kg_m2, rel=0.10)
    for key in ("period_s", "peak_bit_speed_rad_s", "mean_bit_speed_rad_s"):
        assert abs(result.errors[key]) <= 0.02, key


def test_the_docs_synthetic_log_block_writes_a_log_that_calibrates(tmp_path, monkeypatch, well):
    doc = Path(__file__).resolve().parents[2] / "docs" / "calibration.md"
    code = doc.read_text().split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    exec(code, {})
    request = CalibrationRequest(tmp_path / "my_log.las", well, identify=FRICTION, refine="off")
    result = calibrate(request)
    for key in FRICTION:
        assert result.identified[key] == pytest.approx(well_value(well, key), rel=0.05), key


def test_a_lab_rigs_log_calibrates_a_lumped_string(tmp_path):
    """A lab rig (a 1 m shaft of 2 mm, a rotor of 4e-4 kg m^2; tau 0.3 ms) with the same
    defects, from a prior 50 % off in stiffness and inertia: the lumped string's k and I_eq
    come back, and the replay's cycles (0.36 s) match the log's."""
    from hil.calibration.synthetic import lab_rig_well

    lab = lab_rig_well()
    path = tmp_path / "lab.csv"
    write_csv(synthetic_log(lab, 6.0, 60.0, 1000.0, Defects(), seed=0), path, digits=12)
    prior = lab.with_changes(bha_inertia_kg_m2=2e-4, polar_moment_m4=1.5 * lab.polar_moment_m4)
    result = calibrate(CalibrationRequest(path, prior))
    assert isinstance(result.string, LumpedFit)
    assert "string.inertia_per_length_kg_m" not in result.identified  # only I_B + I L / 3
    assert result.well.polar_moment_m4 == pytest.approx(lab.polar_moment_m4, rel=0.05)
    assert result.well.bha_inertia_kg_m2 == pytest.approx(lab.bha_inertia_kg_m2, rel=0.05)
    for key in FRICTION:
        assert result.identified[key] == pytest.approx(well_value(lab, key), rel=0.05), key
    assert result.log_stats["period_s"] == pytest.approx(0.36, abs=0.02)
    for key in ("period_s", "peak_bit_speed_rad_s", "mean_bit_speed_rad_s"):
        assert abs(result.errors[key]) <= 0.05, key


def test_a_log_of_the_surface_alone_gives_the_friction_and_the_strings_delay(well, tmp_path):
    """No downhole channel (most rigs): the bit rebuilt from the top's speed and torque
    through the waves, tau and Z from the surface echo; with the glitches on the surface
    speed.  The prior's length is 10 % long: tau, Z and the stiffness come back, I and J
    only as the length lets them (I = Z tau / L)."""
    log = synthetic_log(
        well,
        10.0,
        90.0,
        500.0,
        Defects(glitch_channel="surface_speed", export_lowpass_hz=0.0),
        seed=0,
    )
    del log["bit_speed"], log["torque_on_bit"]
    path = tmp_path / "surface.csv"
    write_csv(log, path)
    result = calibrate(CalibrationRequest(path, well.with_changes(length_m=1.1 * well.length_m)))
    assert "bha.inertia_kg_m2" not in result.identified
    assert result.identified["bit.mu_static"] == pytest.approx(well.mu_static, rel=0.05)
    assert result.identified["bit.mu_coulomb"] == pytest.approx(well.mu_coulomb, rel=0.05)
    assert result.identified["bit.stribeck_velocity_rad_s"] == pytest.approx(1.0, rel=0.10)
    assert result.well.constants().tau == pytest.approx(well.constants().tau, rel=0.01)
    assert result.well.constants().impedance == pytest.approx(well.constants().impedance, rel=0.01)
    assert _stiffness(result.well) == pytest.approx(_stiffness(well), rel=0.02)
    for key in ("period_s", "peak_bit_speed_rad_s", "mean_bit_speed_rad_s"):
        assert abs(result.errors[key]) <= 0.05, key
    with pytest.raises(LogError, match="does not show the BHA's inertia"):
        calibrate(CalibrationRequest(path, well, identify=["bha.inertia_kg_m2"]))


@pytest.mark.slow
def test_a_log_of_the_reference_solver_gives_back_its_well(well, tmp_path):
    """The log made by the wave equation's own solver (a chain of 1000 segments, no delay
    equation), with the defects: what the emulator's equations identify holds on it."""
    path = tmp_path / "reference.csv"
    write_csv(synthetic_log(well, 10.0, 90.0, 500.0, Defects(), seed=0, solver="reference"), path)
    result = calibrate(CalibrationRequest(path, well))
    for key in FRICTION:
        assert result.identified[key] == pytest.approx(well_value(well, key), rel=0.05), key
    assert _stiffness(result.well) == pytest.approx(_stiffness(well), rel=0.10)
    assert result.well.bha_inertia_kg_m2 == pytest.approx(well.bha_inertia_kg_m2, rel=0.10)
    assert result.well.top_damping_n_m_s == pytest.approx(well.top_damping_n_m_s, rel=0.02)
    # the emulator replays the other solver's log: over 8 held-out cycles the two differ
    for key in ("period_s", "peak_bit_speed_rad_s"):
        assert abs(result.errors[key]) <= 0.20, key
    assert abs(result.errors["mean_bit_speed_rad_s"]) <= 0.05


def test_a_lab_log_without_a_surface_torque_gives_the_lumped_string_from_the_tops_speed(tmp_path):
    """A lab rig's usual log: the bit's speed, torque and WOB and the top's speed, no surface
    torque.  The spring's torque T + I_eq z' changes as k (v - z): k and I_eq come back,
    and the replay's cycles match the log's."""
    from hil.calibration.synthetic import lab_rig_well

    lab = lab_rig_well()
    log = synthetic_log(lab, 6.0, 60.0, 1000.0, Defects(), seed=0)
    del log["surface_torque"]
    path = tmp_path / "lab.csv"
    write_csv(log, path, digits=12)
    prior = lab.with_changes(bha_inertia_kg_m2=2e-4, polar_moment_m4=1.5 * lab.polar_moment_m4)
    result = calibrate(CalibrationRequest(path, prior, refine="off"))
    assert isinstance(result.string, LumpedFit) and "no surface torque" in result.string.method
    assert result.string.stiffness_n_m_rad == pytest.approx(_stiffness(lab), rel=0.10)
    assert result.string.inertia_kg_m2 == pytest.approx(
        lab.bha_inertia_kg_m2 + 1.2331e-8 / 3, rel=0.10
    )
    for key in ("period_s", "peak_bit_speed_rad_s", "mean_bit_speed_rad_s"):
        assert abs(result.errors[key]) <= 0.10, key
