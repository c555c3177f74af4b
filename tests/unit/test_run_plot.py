"""The run plot shows what a rig shows: the string top's speed (the encoder's) beside the
bit's, the drive's motor variable labelled for what it is, in the units asked for."""

from __future__ import annotations

from unittest import mock

import numpy as np

from hil.evaluation.signals import Signals
from hil.plots import runs
from hil.units import UNITS


def _signals() -> Signals:
    t = np.linspace(0.0, 10.0, 101)
    return Signals(
        t=t,
        bit_speed=np.full_like(t, 8.0),
        top_drive_speed=np.full_like(t, 11.8),
        torque_on_bit=np.full_like(t, 9000.0),
        axial_y=np.zeros_like(t),
        surface_speed=np.full_like(t, 8.0) + 0.1 * np.sin(t),
        surface_torque=np.full_like(t, 12000.0),
        stuck=np.zeros_like(t, dtype=bool),
    )


def _speed_lines(units_name: str, tmp_path) -> dict[str, np.ndarray]:
    captured = {}

    def keep(fig, path, bottom=0.0):
        captured["fig"] = fig

    with mock.patch.object(runs, "save_figure", keep):
        runs.plot_trace(_signals(), tmp_path / "run.png", "t", 8.0, (), UNITS[units_name])
    top = captured["fig"].axes[0]
    return {line.get_label(): np.asarray(line.get_ydata()) for line in top.get_lines()}


def test_the_string_top_is_plotted_beside_the_bit_and_the_motor_variable_named(tmp_path):
    lines = _speed_lines("si", tmp_path)
    trace = _signals()
    assert np.array_equal(lines["string top (the rig's encoder)"], trace.surface_speed)
    assert np.array_equal(lines["bit"], trace.bit_speed)
    assert np.array_equal(lines["drive's motor variable Omega (3)"], trace.top_drive_speed)


def test_in_field_units_every_speed_is_in_rpm(tmp_path):
    lines = _speed_lines("field", tmp_path)
    rpm = 60.0 / (2.0 * np.pi)
    assert np.allclose(lines["string top (the rig's encoder)"], _signals().surface_speed * rpm)
    assert np.allclose(lines["bit"], 8.0 * rpm)


def _dashboard_lines(tmp_path) -> dict[str, np.ndarray]:
    """The review dashboard's speed panel, from traces of the five speeds a run writes."""
    from hil.review import report
    from hil.review.rrd import RrdContents

    t_ns = np.arange(0, 10_000_000_000, 100_000_000)
    flat = {"plant/bit_speed": 8.0, "plant/top_drive_speed": 11.8, "controller/command": 11.8}
    flat |= {"plant/surface_speed": 8.1, "controller/stick_slip_floor": 3.0}
    contents = RrdContents(series={k: (t_ns, np.full(len(t_ns), v)) for k, v in flat.items()})
    captured = {}

    def keep(fig, path, bottom=0.0):
        captured["fig"] = fig

    with mock.patch.object(runs, "save_figure", keep):
        report.plot_dashboard(contents, tmp_path / "dashboard.png", "t", UNITS["si"])
    top = captured["fig"].axes[0]
    return {line.get_label(): line for line in top.get_lines()}


def test_the_review_dashboard_names_each_speed_and_hides_none(tmp_path):
    lines = _dashboard_lines(tmp_path)
    assert set(lines) == {
        "bit",
        "string top (the rig's encoder)",
        "drive's motor variable Omega (3)",
        "command",
        "stick-slip floor",
    }
    # the motor variable follows the command it is given: dashed and wider, so both show
    motor, command = lines["drive's motor variable Omega (3)"], lines["command"]
    assert motor.get_linestyle() == "--" and motor.get_linewidth() > command.get_linewidth()
    assert np.array_equal(motor.get_ydata(), command.get_ydata())
