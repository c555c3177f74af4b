"""The friction map of controller.friction_map: the bit's friction read off the torque
balance, binned per unit WOB, and the curve it shows against the curve that made it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.floor import stick_slip_floor, told_friction
from controller.friction_map import PERSISTENCE, FrictionMap
from rigkit.well import default_well, sliding_bit_torque

WELL = default_well()
ZETA = WELL.constants().impedance
DT = 0.01


def _map(told=WELL) -> FrictionMap:
    return FrictionMap(told_friction(told), ZETA, told.bha_inertia_kg_m2, 60.0)


def _slide(fm: FrictionMap, rock, speeds, read_wob=None, seconds=1.0):
    """Steady sliding at each speed: the string top at the bit's speed, the surface torque
    the rock's friction at it (the torque balance of a bit that does not accelerate), the
    WOB the rig reads ``read_wob`` (default: the rock's, as a drawworks reads it)."""
    wob = rock.weight_on_bit_n if read_wob is None else read_wob
    for z in speeds:
        torque = float(sliding_bit_torque(rock, z))
        for _ in range(round(seconds / DT)):
            fm.add(z, 0.0, z, torque, wob, DT)


def _floor(fm: FrictionMap, wob: float) -> float:
    return stick_slip_floor(fm.estimate(wob), ZETA)


def _true_floor(rock) -> float:
    return stick_slip_floor(told_friction(rock), ZETA)


def test_before_any_sample_the_curve_is_the_told_wells():
    fm = _map()
    assert not fm.curve().identified
    assert _floor(fm, WELL.weight_on_bit_n) == pytest.approx(2.905, abs=1e-3)


def test_one_speed_gives_the_level_not_the_slope():
    lighter = WELL.with_changes(weight_on_bit_n=0.7 * WELL.weight_on_bit_n)
    fm = _map()
    _slide(fm, lighter, [10.0], read_wob=WELL.weight_on_bit_n, seconds=30.0)  # no WOB read
    fit = fm.curve()
    assert not fit.identified  # the told shape, at the level the bins measured
    assert _floor(fm, WELL.weight_on_bit_n) == pytest.approx(_true_floor(lighter), abs=2e-3)


def test_another_shape_seen_over_a_range_of_speeds_is_identified():
    steep = WELL.with_changes(
        mu_static=0.9, mu_coulomb=0.36, stribeck_decay=0.9, stribeck_velocity_rad_s=3.0
    )
    fm = _map()
    _slide(fm, steep, np.arange(3.0, 10.01, 0.25), seconds=1.0)
    for _ in range(PERSISTENCE + 1):
        _slide(fm, steep, [9.0], seconds=1.0)
    assert fm.curve().identified
    assert _floor(fm, WELL.weight_on_bit_n) == pytest.approx(_true_floor(steep), rel=0.02)


def test_a_change_of_wob_is_not_mistaken_for_a_stribeck_curve():
    fm = _map()
    for z, share in zip(np.arange(10.0, 3.0, -0.25), np.linspace(1.0, 0.6, 28), strict=True):
        _slide(
            fm, WELL.with_changes(weight_on_bit_n=share * WELL.weight_on_bit_n), [z], seconds=0.5
        )
    wob = 0.6 * WELL.weight_on_bit_n
    _slide(fm, WELL.with_changes(weight_on_bit_n=wob), [3.0], seconds=10.0)
    assert _floor(fm, wob) == pytest.approx(
        _true_floor(WELL.with_changes(weight_on_bit_n=wob)), abs=5e-3
    )


def test_a_contradiction_shorter_than_the_persistence_leaves_the_told_shape():
    flat = WELL.with_changes(mu_coulomb=0.79 * WELL.mu_static / WELL.mu_static * 0.6)
    fm = _map()
    _slide(fm, flat, np.arange(4.0, 10.01, 0.25), seconds=PERSISTENCE / 25 - 0.05)
    assert not fm.curve().identified


def test_samples_a_rig_cannot_read_the_friction_from_are_left_out():
    fm = _map()
    for z, zdot, v, tq, wob in (
        (0.2, 0.0, 0.2, 9000.0, WELL.weight_on_bit_n),  # stuck, or nearly
        (8.0, 40.0, 8.0, 9000.0, WELL.weight_on_bit_n),  # accelerating hard
        (8.0, 0.0, math.nan, 9000.0, WELL.weight_on_bit_n),
        (8.0, 0.0, 8.0, math.inf, WELL.weight_on_bit_n),
        (8.0, 0.0, 8.0, 9000.0, 0.0),  # no WOB read
        (500.0, 0.0, 500.0, 9000.0, WELL.weight_on_bit_n),  # beyond the drive's range
    ):
        fm.add(z, zdot, v, tq, wob, DT)
    assert fm.samples == 0
    assert _floor(fm, WELL.weight_on_bit_n) == pytest.approx(2.905, abs=1e-3)
