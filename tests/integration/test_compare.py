"""``stickslip compare``: the baselines as measured in the field study, and the product
against them, checked row by row from the runs (not through the report's own verdict)."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import resources

import pytest

from hil.studies.compare import SETPOINTS, run_compare
from hil.studies.compare_report import STICK_FREE_CASES, comparison, dominance, passed, verdict
from hil.studies.names import BASELINES
from rigkit.well import default_well

WELL = default_well()
# the head-to-head the issue measured (SSI; "stall"; a stick fraction; or rad/s slow)
MEASURED = {
    "stiff": {3: "stall", 4: "stall", 5: "stall", 10: ("stuck", 0.49), 30: ("slow", 3.8)},
    # at 3 rad/s on the drive's 80 rad/s^2 (0.085 was measured on an unlimited one)
    "softtorque": {3: 0.174, 4: 0.039, 5: 0.032, 10: 0.015, 30: 0.007},
    "softspeed": {3: 0.051, 4: 0.002, 5: 0.001, 10: 0.000, 30: 0.000},
    "ztorque": {3: 0.042, 4: 0.032, 5: 0.025, 10: 0.010, 30: 0.000},
    # (26) on the surface observer: at 10 rad/s the bit still turns now and then
    "paper": {3: "stall", 4: "stall", 5: "stall", 10: ("stuck", 0.81), 30: ("slow", 6.3)},
}
SSI_NOISE = 0.02  # absolute: near 3 rad/s the last 30 s still hold a decaying transient


WIRED = "product (wired pipe)"
# where the product dominates every baseline at 5 and 10 rad/s (compare.json's exceptions
# list the rest: docs/laws.md)
DOMINATED_CASES = ("nominal", "len0.9", "len1.1", "len2", "len4", "tauhat0.9", "tauhat1.1")


@pytest.fixture(scope="module")
def nominal():
    rows, traces = run_compare(
        WELL, (*BASELINES, "paper", "product"), SETPOINTS, ("nominal",), wob_assist=()
    )
    return {(r["label"], r["setpoint"]): r for r in rows}, traces


@pytest.fixture(scope="module")
def robustness():
    cases = (*STICK_FREE_CASES, "dist_paper", *DOMINATED_CASES[1:])
    rows, _ = run_compare(
        WELL, (*BASELINES, "product"), (3.5, 4.0, 5.0, 10.0, 30.0), cases, wob_assist=()
    )
    return rows


@pytest.mark.slow
def test_the_baselines_reproduce_the_field_measurements(nominal):
    table, _ = nominal
    for law, cells in MEASURED.items():
        for setpoint, expected in cells.items():
            row = table[(law, float(setpoint))]
            where = f"{law} at {setpoint}"
            if expected == "stall":
                assert row["bit_speed_mean"] < 0.1, where
            elif isinstance(expected, tuple) and expected[0] == "stuck":
                assert row["stick_fraction"] == pytest.approx(expected[1], abs=0.03), where
            elif isinstance(expected, tuple):
                assert row["stick_free"], where
                slow = setpoint - row["bit_speed_mean"]
                assert slow == pytest.approx(expected[1], abs=0.15), where
            else:
                assert row["stick_free"], where
                assert row["ssi"] == pytest.approx(expected, abs=SSI_NOISE), where


@pytest.mark.slow
@pytest.mark.parametrize("label", ["product", WIRED])
def test_product_holds_every_request_from_3_rad_s(nominal, label):
    table, _ = nominal
    for setpoint in SETPOINTS:
        row = table[(label, setpoint)]
        assert row["stick_free"], setpoint
        assert abs(row["bit_speed_mean"] / setpoint - 1.0) <= 0.01, setpoint
    assert table[(label, 5.0)]["settle_s"] <= {"product": 6.5, WIRED: 4.6}[label]


@pytest.mark.slow
def test_product_beats_the_best_stick_free_baseline_at_every_setpoint(nominal):
    table, _ = nominal
    for setpoint in SETPOINTS:
        ours = table[("product", setpoint)]
        rivals = [table[(b, setpoint)] for b in BASELINES if table[(b, setpoint)]["stick_free"]]
        assert rivals, setpoint  # the soft baselines hold every request from 3 rad/s
        assert ours["ssi"] <= min(r["ssi"] for r in rivals) or ours["ssi"] < 0.005
        settles = [r["settle_s"] for r in rivals if r["settle_s"] is not None]
        assert ours["settle_s"] <= min(settles), setpoint
        peak = min(r["peak_surface_torque"] for r in rivals)
        assert ours["peak_surface_torque"] <= 1.05 * peak, setpoint


@pytest.mark.slow
def test_product_is_stick_free_in_every_robustness_case(robustness):
    table = {(r["case"], r["label"], r["setpoint"]): r for r in robustness}
    for case in STICK_FREE_CASES:
        for setpoint in (5.0, 10.0):
            assert table[(case, "product", setpoint)]["stick_free"], (case, setpoint)
    for setpoint in (3.5, 4.0, 5.0, 10.0, 30.0):
        row = table[("dist_paper", "product", setpoint)]
        assert row["stick_free"] and abs(row["bit_speed_error"]) <= 0.01, setpoint


@pytest.mark.slow
def test_product_dominates_where_the_rig_knows_its_well(robustness, nominal):
    rows = [*robustness, *nominal[0].values()]
    for label in ("product", WIRED):
        short = [
            e
            for e in dominance(rows, label)
            if e["case"] in DOMINATED_CASES and e["setpoint"] in (5.0, 10.0)
        ]
        assert not short, (label, short)


def test_a_torque_limited_drive_holds_5_rad_s_and_settles_before_the_baselines():
    """``tlim``: a 2900 kg m^2 top whose motor has twice the static friction torque; the law
    told the limit and the loop's bandwidth, on the surface signals.  Its first break-aways
    leave the bit in a cycle; the raised request brings it out (docs/laws.md)."""
    rows, _ = run_compare(
        WELL, (*BASELINES, "product"), (4.0, 5.0), ("tlim",), wired_pipe=(), wob_assist=()
    )
    for setpoint in (4.0, 5.0):
        ours = next(r for r in rows if r["label"] == "product" and r["setpoint"] == setpoint)
        assert ours["stick_free"] and abs(ours["bit_speed_error"]) <= 0.01, setpoint
        rivals = [
            r["settle_s"]
            for r in rows
            if r["controller"] in BASELINES and r["setpoint"] == setpoint and r["stick_free"]
        ]
        assert rivals and ours["settle_s"] <= min(s for s in rivals if s is not None)


def test_the_controller_says_when_it_raises_the_request_out_of_a_cycle_and_when_it_is_back():
    """The same ``tlim`` run through the controller's own runtime: the raised request is an
    event each way, and the run holds the driller's 5 rad/s."""
    from hil.engines.virtual_loop import run_virtual
    from hil.studies.compare import Job, job_scenario

    run = run_virtual(job_scenario(WELL, Job("product", 5.0, "tlim", engine="runtime")))
    said = [text for _, text in run.events if "stick-slip cycle" in text]
    assert said[0].startswith("stick-slip cycle: aiming") and "request 5 rad/s" in said[0]
    assert said[-1] == "stick-slip cycle left: back at the request 5 rad/s"
    assert not run.summary["stick_slip"] and abs(run.summary["bit_speed_error"]) <= 0.01


@pytest.mark.slow
def test_every_row_says_what_the_law_was_told(robustness):
    tau = WELL.constants().tau
    for row in robustness:
        law, plant = row["law_tau_s"], row["plant_tau_s"]
        case = row["case"]
        expected_plant = {"len0.9": 0.9, "len1.1": 1.1, "len2": 2.0, "len4": 4.0}.get(case, 1.0)
        assert plant == pytest.approx(expected_plant * tau, rel=1e-9), case
        if case in ("len2", "len4"):
            assert law == pytest.approx(plant, rel=1e-9)  # the rig knows its string
        elif case.startswith("tauhat"):
            assert law == pytest.approx(float(case[len("tauhat") :]) * tau, rel=1e-9)
        elif case == "estimate_off":
            assert law == pytest.approx(1.1 * tau, rel=1e-9)
        else:
            assert law == pytest.approx(tau, rel=1e-9), case  # the estimate is nominal
        assert row["sensing"] in ("surface", "mwd")
        assert (row["label"] == WIRED) == (row["sensing"] == "mwd")


@pytest.mark.slow
def test_the_traces_at_5_rad_s_come_back_for_the_plot(nominal):
    _, traces = nominal
    assert set(traces) == {*BASELINES, "paper", "product", WIRED}
    assert traces["product"].t[-1] == pytest.approx(60.0, abs=0.01)


def _row(law, setpoint, ssi, settle, peak, free=True, mean=None, case="nominal"):
    return {
        "controller": law,
        "label": law,
        "sensing": "surface",
        "setpoint": setpoint,
        "case": case,
        "plant_tau_s": 0.37,
        "law_tau_s": 0.37,
        "stick_free": free,
        "stick_fraction": 0.0 if free else 0.5,
        "ssi": ssi,
        "bit_speed_mean": setpoint if mean is None else mean,
        "bit_speed_error": 0.0 if mean is None else mean / setpoint - 1.0,
        "settle_s": settle,
        "peak_surface_torque": peak,
        "stuck_s": 0.0,
        "wob_assist": False,
    }


def test_the_verdict_compares_with_the_best_stick_free_baseline_only():
    rows = [
        _row("softspeed", 5.0, ssi=0.001, settle=20.0, peak=12_000.0),
        _row("stiff", 5.0, ssi=2.0, settle=1.0, peak=9_000.0, free=False),  # ignored
        _row("product", 5.0, ssi=0.0, settle=19.9, peak=12_550.0),
    ]
    (check,) = verdict(rows)
    assert check["holds"] and check["ssi"] and check["settle"] and check["peak"]
    rows[-1] = _row("product", 5.0, ssi=0.0, settle=20.1, peak=12_700.0)
    (check,) = verdict(rows)
    assert not check["settle"] and not check["peak"] and not passed(check)
    rows[-1] = _row("product", 5.0, ssi=0.0, settle=1.0, peak=1.0, mean=5.1)  # 2 % fast
    assert not verdict(rows)[0]["holds"]


def test_dominance_lists_each_shortfall_against_the_baseline_that_shows_it():
    rows = [
        _row("softspeed", 5.0, ssi=0.001, settle=20.0, peak=12_000.0, case="fric_flat"),
        _row("ztorque", 5.0, ssi=0.02, settle=15.0, peak=13_000.0, mean=5.2, case="fric_flat"),
        _row("stiff", 5.0, ssi=2.0, settle=1.0, peak=9_000.0, free=False, case="fric_flat"),
        _row("product", 5.0, ssi=0.0, settle=14.0, peak=12_500.0, case="fric_flat"),
    ]
    assert dominance(rows) == []
    assert comparison(rows)["product_dominates"] is True
    rows[-1] = _row("product", 5.0, ssi=0.3, settle=16.0, peak=12_700.0, free=False)
    rows[-1]["case"] = "fric_flat"
    found = {(e["what"], e["baseline"]) for e in dominance(rows)}
    assert found == {
        ("holds", "softspeed"),
        ("settle_s", "ztorque"),
        ("peak_surface_torque", "softspeed"),
    }
    report = comparison(rows)
    assert report["product_dominates"] is False and len(report["exceptions"]) == 3
    # where no baseline is stick-free there is nothing to dominate
    assert dominance([r for r in rows if r["controller"] in ("stiff", "product")]) == []


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, cwd=cwd
    )


@pytest.mark.process
def test_the_cli_writes_json_markdown_and_plots_with_progress(tmp_path):
    out = tmp_path / "cmp"
    done = _cli(
        "compare",
        "--controllers",
        "softspeed,product",
        "--setpoints",
        "5",
        "8",
        "--cases",
        "nominal",
        "--out",
        str(out),
    )
    assert done.returncode == 0, done.stderr
    assert "compare: 7/7" in done.stderr
    report = json.loads((out / "compare.json").read_text())
    rows = report["rows"]
    assert {(r["label"], r["setpoint"]) for r in rows} == {
        ("softspeed", 5.0),
        ("softspeed", 8.0),
        ("product", 5.0),
        ("product", 8.0),
        (WIRED, 5.0),
        (WIRED, 8.0),
        ("product (WOB assist)", 5.0),  # up to twice the floor: not at 8 rad/s
    }
    contract = "stick_fraction ssi bit_speed_mean bit_speed_error peak_surface_torque settle_s"
    for key in [*contract.split(), "stuck_s", "sensing", "plant_tau_s", "law_tau_s"]:
        assert all(key in r for r in rows)
    assert report["product_dominates"] is (not report["exceptions"])
    assert set(report["wired_pipe"]) == {WIRED}
    text = (out / "compare.md").read_text()
    assert "| product |" in text and "## Verdict" in text
    assert (out / "compare_ssi_error.png").stat().st_size > 10_000
    assert (out / "compare_traces_5.png").stat().st_size > 10_000
    result = json.loads(done.stdout)
    assert result["product_wins"] is True and result["product_dominates"] is True


@pytest.mark.process
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--controllers", "softerspeed"), "--controllers: unknown law 'softerspeed'"),
        (("--cases", "wob2"), "--cases: unknown case 'wob2'"),
        (("--setpoints", "-1"), "--setpoints: a requested bit speed must be > 0"),
        (("--setpoints", "fast"), "--setpoints:"),
    ],
)
def test_bad_names_are_one_line_and_exit_2(tmp_path, args, message):
    done = _cli("compare", "--out", str(tmp_path), *args)
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.process
def test_a_well_where_a_tuning_rule_is_undefined_names_the_field(tmp_path):
    source = resources.files("rigkit").joinpath("default_well.toml").read_text()
    soft_top = tmp_path / "soft.toml"  # c_a = 200 N m s, below zeta = 299 N m s
    soft_top.write_text(source.replace("top_damping_n_m_s = 2000.0", "top_damping_n_m_s = 200.0"))
    done = _cli(
        "compare",
        "--well",
        str(soft_top),
        "--controllers",
        "softtorque",
        "--out",
        str(tmp_path / "o"),
    )
    assert done.returncode == 2
    assert "string.top_damping_n_m_s" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_the_wob_assist_rows_hold_a_request_below_the_floor():
    rows, _ = run_compare(WELL, ("softspeed", "product"), (2.5,), ("nominal",), wired_pipe=())
    by = {r["label"]: r for r in rows}
    assisted = by["product (WOB assist)"]
    assert assisted["wob_assist"] and assisted["sensing"] == "surface"
    assert assisted["stick_free"] and abs(assisted["bit_speed_error"]) <= 0.01
    assert not by["product"]["stick_free"] and not by["softspeed"]["stick_free"]
    verdict = comparison(rows)["wob_assist"]["product (WOB assist)"]
    assert verdict == {"dominates": True, "exceptions": []}
