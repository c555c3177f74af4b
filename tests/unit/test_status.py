"""The driller's status: severity over the window against hand-computed values and
against the study metrics' own implementation, and which alarm conditions hold."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from controller.alarms import AlarmSettings
from controller.floor import FrictionEstimate
from controller.status import StatusMonitor, StatusSettings, severity
from hil.evaluation.metrics import summarize
from rigkit.well import default_well


def test_severity_by_hand():
    z = np.array([0.0, 0.0, 10.0, 20.0, 10.0])
    ssi, stuck = severity(z, 0.1)
    assert ssi == pytest.approx(20.0 / (2 * 8.0))  # (max - min) / (2 mean), mean 8
    assert stuck == pytest.approx(2 / 5)
    assert severity(np.array([]), 0.1) == (None, None)
    assert severity(np.zeros(4), 0.1) == (None, 1.0)  # a stalled bit has no severity


def test_severity_agrees_with_the_study_metrics_on_a_stick_slip_cycle():
    t = np.arange(0.0, 20.0, 0.01)
    z = np.maximum(0.0, 10.0 * np.sin(2 * np.pi * t / 4.0) + 6.0)
    ssi, stuck = severity(z, 0.1)
    reference = summarize(t, z, np.zeros_like(t), window_s=float(t[-1] - t[0]))
    assert ssi == pytest.approx(reference["ssi"])
    assert stuck == pytest.approx(reference["stick_fraction"])


class _FakeCore(SimpleNamespace):
    """The core's fields the status reads, and its surface rule written out here: the
    law, an observer or surface sensing for a distrusted MWD reads the surface, silent
    past the stale timeout; the friction it has measured is the told well's."""

    def friction(self):
        return self.law.friction

    @property
    def impedance(self):
        return self.law.context.well.constants().impedance

    @property
    def needs_surface(self):
        return self.law.reads_surface or self.observer is not None or bool(self.distrusted)

    def surface_silent(self, now_ns):
        heard = self.last_surface_ns
        return heard is None or now_ns - heard > self.safety.stale_timeout_s * 1e9


def _law(reads_surface=False, well=None):
    """A law's face the status reads: what it reads, its told well and friction."""
    told = well or default_well()
    terms = told.constants()
    friction = FrictionEstimate(
        terms.coulomb_torque,
        terms.static_torque - terms.coulomb_torque,
        told.stribeck_decay / told.stribeck_velocity_rad_s,
        told.bit_viscous_damping_n_m_s,
        told.weight_on_bit_n,
    )
    return SimpleNamespace(
        reads_bit_speed=True,
        reads_surface=reads_surface,
        context=SimpleNamespace(well=told),
        friction=friction,
    )


def _core(**changes):
    core = _FakeCore(
        state="active",
        standby=False,
        period_s=0.01,
        setpoint_target=8.0,
        law=_law(),
        settings=SimpleNamespace(sensing="mwd"),
        observer=None,
        gate=SimpleNamespace(stale=lambda now: False, last_accept_ns=0),
        last_surface_ns=0,
        safety=SimpleNamespace(stale_timeout_s=0.5),
        startup_s=0.0,
        distrusted="",
    )
    for key, value in changes.items():
        setattr(core, key, value)
    return core


def _monitor():
    return StatusMonitor(StatusSettings(window_s=2.0), AlarmSettings(), 0.01, 0.1)


def _feed(monitor, values, state="active", setpoint=8.0):
    for z in values:
        monitor.observe(z, state, setpoint)


def _conditions(monitor, core, now_ns=0, waiting=False):
    monitor.ssi, monitor.stick_fraction = severity(np.array(monitor.window), 0.1)
    return monitor.conditions(core, now_ns, waiting)


def test_a_start_from_rest_is_not_stick_slip_a_stuck_bit_after_drilling_is():
    monitor = _monitor()
    _feed(monitor, np.linspace(0.0, 6.0, 150))  # spinning up, below 80 % of 8
    assert not monitor.drilling and len(monitor.window) == 0
    _feed(monitor, np.full(200, 8.0))
    assert _conditions(monitor, _core()) == set()
    _feed(monitor, [0.0] * 5 + [8.0] * 95)  # stuck 5 % of the last second
    assert "stick_slip" in _conditions(monitor, _core())


def test_engaging_again_starts_the_window_again():
    monitor = _monitor()
    _feed(monitor, [8.0] * 100 + [0.0] * 100)
    _feed(monitor, [0.0] * 10, state="standby")
    _feed(monitor, [0.0] * 10, state="active")
    assert not monitor.drilling and len(monitor.window) == 0


def test_a_bit_stuck_a_whole_window_while_engaged_is_a_stall():
    monitor = _monitor()
    _feed(monitor, [0.0] * 199)
    assert "bit_stalled" not in _conditions(monitor, _core())
    _feed(monitor, [0.0])
    assert "bit_stalled" in _conditions(monitor, _core())


@pytest.mark.parametrize(
    ("changes", "waiting", "expected"),
    [
        ({"state": "fault"}, False, {"fault"}),
        ({"state": "fallback"}, False, {"feedback_lost"}),
        ({"state": "standby", "standby": True}, False, {"other_writer"}),
        ({"gate": SimpleNamespace(stale=lambda now: True, last_accept_ns=0)}, False, {"mwd_link"}),
        # never heard yet: waiting for a peer that starts later, until 5 s into the start
        ({"gate": SimpleNamespace(stale=lambda now: True, last_accept_ns=None)}, False, set()),
        (
            {
                "gate": SimpleNamespace(stale=lambda now: True, last_accept_ns=None),
                "startup_s": 5.0,
            },
            False,
            {"mwd_link"},
        ),
        (
            {
                "settings": SimpleNamespace(sensing="surface"),
                "last_surface_ns": 10**9,
                "observer": object(),
                "gate": SimpleNamespace(stale=lambda now: True, last_accept_ns=0),
            },
            False,
            set(),
        ),
        ({"law": _law(reads_surface=True), "last_surface_ns": None}, False, set()),
        (
            {"law": _law(reads_surface=True), "last_surface_ns": None, "startup_s": 5.0},
            False,
            {"surface_link"},
        ),
        ({}, True, {"tool_clock"}),
        ({"distrusted": "mwd_implausible", "last_surface_ns": 10**9}, False, {"mwd_distrusted"}),
        ({"distrusted": "mwd_stuck", "last_surface_ns": None}, False, {"mwd_distrusted"}),
        (
            {"distrusted": "mwd_jumps", "last_surface_ns": None, "startup_s": 5.0},
            False,
            {"mwd_distrusted", "surface_link"},
        ),
        ({"setpoint_target": 2.5}, False, {"below_floor"}),  # the paper's floor: 2.90 rad/s
        ({"setpoint_target": 2.5, "state": "standby"}, False, set()),  # not while handed back
    ],
)
def test_each_condition_from_the_core(changes, waiting, expected):
    assert _conditions(_monitor(), _core(**changes), 10**9, waiting) == expected


def test_surface_signals_older_than_the_stale_timeout_are_silent():
    core = _core(law=_law(reads_surface=True))
    core.last_surface_ns = 0
    assert _conditions(_monitor(), core, now_ns=400_000_000) == set()
    assert _conditions(_monitor(), core, now_ns=600_000_000) == {"surface_link"}
