"""``stickslip simulate`` and ``figures`` end to end, in-process."""

from __future__ import annotations

import csv
import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from hil.cli import main
from hil.evaluation.metrics import METRIC_KEYS, TRACKING_KEYS


def _columns(csv_path):
    with csv_path.open() as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_simulate_writes_csv_summary_and_plot(tmp_path):
    csv_path, summary_path, plot_path = tmp_path / "r.csv", tmp_path / "s.json", tmp_path / "p.png"
    code = main(
        [
            "simulate",
            "--omega0",
            "10",
            "--duration",
            "12",
            "--csv",
            str(csv_path),
            "--summary",
            str(summary_path),
            "--plot",
            str(plot_path),
        ]
    )
    assert code == 0
    header, data = _columns(csv_path)
    assert header == [
        "t_s",
        "bit_speed_rad_s",
        "top_drive_speed_rad_s",
        "torque_on_bit_n_m",
        "axial_y_m",
        "surface_speed_rad_s",
        "surface_torque_n_m",
    ]
    t, z = data[:, 0], data[:, 1]
    assert t[0] == 0.0 and t[-1] == pytest.approx(12.0, abs=2e-3)
    assert np.all(np.diff(t) > 0) and np.diff(t).max() < 2e-3  # every model step, in order
    assert np.all(data[:, 2] == 10.0)  # open loop: the top drive at Omega0
    summary = json.loads(summary_path.read_text())
    for key in METRIC_KEYS:
        assert key in summary
    # the summary's metrics, recomputed by hand from the CSV over the last half (6 s)
    last = z[t >= t[-1] - 6.0]
    mean = last.mean()
    assert summary["bit_speed_mean"] == pytest.approx(mean, rel=2e-3)
    assert summary["bit_speed_max"] == pytest.approx(last.max(), rel=1e-6)
    assert summary["bit_speed_min"] == pytest.approx(last.min(), abs=1e-6)
    assert summary["ssi"] == pytest.approx((last.max() - last.min()) / (2 * mean), rel=2e-3)
    stuck = np.mean(np.abs(last) <= 0.1)
    assert summary["stick_fraction"] == pytest.approx(stuck, abs=2e-3)
    assert summary["stick_slip"] is bool(stuck >= 0.01) is True
    assert summary["peak_surface_torque"] == pytest.approx(np.abs(data[:, 6]).max(), rel=1e-6)
    image = plt.imread(plot_path)
    assert image.shape[0] > 200 and image.shape[1] > 300
    assert len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 20  # drawn, not blank


def test_closed_loop_at_40_has_no_stick_slip(capsys):
    assert main(["simulate", "--omega0", "40", "--controller", "paper", "--duration", "20"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["stick_slip"] is False
    assert summary["bit_speed_max"] - summary["bit_speed_min"] < 0.01


def test_window_flag(capsys, tmp_path):
    csv_path = tmp_path / "r.csv"
    args = ["simulate", "--omega0", "10", "--duration", "10", "--window", "2"]
    assert main([*args, "--csv", str(csv_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["window_s"] == 2.0
    _, data = _columns(csv_path)
    t, z = data[:, 0], data[:, 1]
    last = z[t >= t[-1] - 2.0]  # the metrics are of the last 2 s, not the last half
    assert summary["bit_speed_max"] == pytest.approx(last.max(), rel=1e-6)
    assert summary["bit_speed_mean"] == pytest.approx(last.mean(), rel=2e-3)


@pytest.mark.parametrize(
    "args",
    [
        ["--omega0", "nan"],
        ["--omega0", "10", "--duration", "inf"],
        ["--omega0", "10", "--disturbance", "-1"],
        ["--omega0", "10", "--duration", "0"],
        ["--omega0", "10", "--window", "1e9"],
    ],
)
def test_bad_flags_are_refused(args, capsys):
    try:
        code = main(["simulate", *args])
    except SystemExit as exc:  # argparse refuses the value itself
        code = exc.code
    assert code == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.slow
def test_figures_writes_the_six_paper_figures(tmp_path):
    assert main(["figures", "--out", str(tmp_path), "--duration", "20"]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("fig*.png"))
    assert [name[:4] for name in pngs] == ["fig2", "fig3", "fig4", "fig5", "fig6", "fig7"]
    table = json.loads((tmp_path / "metrics.json").read_text())
    assert table["none@10"]["stick_slip"] is True
    assert table["none@40"]["stick_slip"] is False
    assert "| none@10 |" in (tmp_path / "metrics.md").read_text()


def test_simulate_requests_a_bit_speed_apart_from_the_engagement_speed(capsys):
    args = ["simulate", "--omega0", "10", "--setpoint", "5", "--duration", "30"]
    assert main([*args, "--controller", "product"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["omega0"], summary["setpoint"]) == (10.0, 5.0)
    for key in TRACKING_KEYS:
        assert key in summary
    assert abs(summary["bit_speed_error"]) < 0.01
    assert summary["bit_speed_error"] == pytest.approx(summary["bit_speed_mean"] / 5.0 - 1.0)
    assert 0.0 < summary["stuck_s"] < 10.0  # the bit stalls on engagement, then slips
    assert summary["settle_s"] is not None and summary["settle_s"] > summary["stuck_s"]
    # the static friction has to pass through the top to break the bit free
    assert summary["peak_surface_torque"] > 0.8 * 97347.0 * 0.155575 * 0.8


def test_version_is_the_packages(capsys):
    import tomllib
    from pathlib import Path

    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    expected = tomllib.loads(pyproject.read_text())["project"]["version"]
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"stickslip {expected}"


def test_an_output_file_in_a_missing_folder_is_refused_before_the_run(tmp_path, capsys):
    target = tmp_path / "nonexistent" / "x.csv"
    with pytest.raises(SystemExit) as done:
        main(["simulate", "--omega0", "10", "--csv", str(target)])
    assert done.value.code == 2
    assert "no such folder" in capsys.readouterr().err
    assert not target.parent.exists()


@pytest.mark.process
def test_review_into_a_closed_pipe_ends_quietly(tmp_path):
    import subprocess

    from hil.harness.session import entry_point
    from rigkit.telemetry import TraceSink

    sink = TraceSink(str(tmp_path / "events.rrd"), "pipe")
    for k in range(5000):  # far more text than a pipe holds
        sink.event(k, f"event number {k} with some words to fill the pipe")
    sink.close()
    review = subprocess.Popen(
        [*entry_point("stickslip"), "review", str(tmp_path / "events.rrd")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert review.stdout is not None and review.stderr is not None
    review.stdout.readline()
    review.stdout.close()  # what `| head -1` does
    err = review.stderr.read().decode()
    assert review.wait(timeout=60) == 0
    assert "Traceback" not in err and "BrokenPipe" not in err
