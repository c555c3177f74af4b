"""The stick-slip floor of controller.floor against the paper's well, worked by hand: the
bit's damping zeta + T'(z) = zeta + c_b - d T_w exp(-d z) changes sign at the floor."""

from __future__ import annotations

import itertools
import math

import pytest

from controller.floor import (
    CURVE_FRACTIONS,
    FrictionEstimate,
    at_weight_on_bit,
    floor_curve,
    max_wob_for_request,
    stick_slip_floor,
    told_friction,
)
from rigkit.well import default_well

WELL = default_well()
ZETA = math.sqrt(WELL.shear_modulus_pa * WELL.polar_moment_m4 * WELL.inertia_per_length_kg_m)


def _friction(wob_scale: float = 1.0) -> FrictionEstimate:
    wob = wob_scale * WELL.weight_on_bit_n
    level = wob * WELL.bit_radius_m
    return FrictionEstimate(
        level * WELL.mu_coulomb,
        level * (WELL.mu_static - WELL.mu_coulomb),
        WELL.stribeck_decay / WELL.stribeck_velocity_rad_s,
        WELL.bit_viscous_damping_n_m_s,
        wob,
    )


@pytest.mark.parametrize(("wob_scale", "floor"), [(0.7, 2.508), (1.0, 2.905), (1.3, 3.196)])
def test_the_floor_moves_with_the_weight_on_bit(wob_scale, floor):
    friction = _friction(wob_scale)
    found = stick_slip_floor(friction, ZETA)
    assert found == pytest.approx(floor, abs=1e-3)
    slope = friction.viscous_n_m_s - friction.decay_s_per_rad * friction.weakening_n_m * math.exp(
        -friction.decay_s_per_rad * found
    )
    assert ZETA + slope == pytest.approx(0.0, abs=1e-9)  # the bit's damping vanishes there


@pytest.mark.parametrize(("request_rad_s", "share"), [(2.0, 0.443), (2.5, 0.695)])
def test_the_highest_wob_for_a_request_puts_its_floor_at_the_request(request_rad_s, share):
    wob = max_wob_for_request(_friction(), ZETA, request_rad_s)
    assert wob / WELL.weight_on_bit_n == pytest.approx(share, abs=1e-3)
    assert stick_slip_floor(_friction(wob / WELL.weight_on_bit_n), ZETA) == pytest.approx(
        request_rad_s, rel=1e-9
    )


@pytest.mark.parametrize("wob_scale", [0.7, 1.3])
def test_the_friction_read_at_another_weight_on_bit_is_that_weights(wob_scale):
    moved = at_weight_on_bit(_friction(), wob_scale * WELL.weight_on_bit_n)
    for field in ("coulomb_n_m", "weakening_n_m", "weight_on_bit_n"):
        assert getattr(moved, field) == pytest.approx(getattr(_friction(wob_scale), field))
    assert moved.decay_s_per_rad == _friction().decay_s_per_rad
    assert moved.viscous_n_m_s == _friction().viscous_n_m_s


def test_the_operating_maps_boundary_is_the_floor_at_each_weight_on_bit():
    curve = floor_curve(_friction(), ZETA)
    assert [wob for wob, _ in curve] == pytest.approx(
        [f * WELL.weight_on_bit_n for f in CURVE_FRACTIONS]
    )
    assert CURVE_FRACTIONS[0] == 0.25 and CURVE_FRACTIONS[-1] == 2.0 and 1.0 in CURVE_FRACTIONS
    at_one = curve[CURVE_FRACTIONS.index(1.0)][1]
    assert at_one == pytest.approx(2.905, abs=1e-3)
    floors = [floor for _, floor in curve]
    assert all(b > a for a, b in itertools.pairwise(floors))
    for wob, floor in curve:
        assert floor == pytest.approx(
            stick_slip_floor(_friction(wob / WELL.weight_on_bit_n), ZETA), rel=1e-12
        )


def test_a_friction_without_enough_weakening_has_no_floor():
    weak = FrictionEstimate(7000.0, 100.0, 0.9, 0.03, 1e5)  # d T_w = 90 < zeta
    assert stick_slip_floor(weak, ZETA) == 0.0
    flat = FrictionEstimate(7000.0, 0.0, 0.9, 0.03, 1e5)
    assert max_wob_for_request(flat, ZETA, 3.0) == math.inf


def test_the_told_friction_is_the_wells_own():
    heavier = WELL.with_changes(
        weight_on_bit_n=1.3 * WELL.weight_on_bit_n, stribeck_decay=0.9, stribeck_velocity_rad_s=2.0
    )
    told = told_friction(heavier)
    level = heavier.weight_on_bit_n * heavier.bit_radius_m
    assert told == FrictionEstimate(
        pytest.approx(level * heavier.mu_coulomb, rel=1e-12),
        pytest.approx(level * (heavier.mu_static - heavier.mu_coulomb), rel=1e-12),
        pytest.approx(heavier.stribeck_decay / heavier.stribeck_velocity_rad_s, rel=1e-12),
        heavier.bit_viscous_damping_n_m_s,
        heavier.weight_on_bit_n,
    )
    # the decay halved: ln(d T_w / zeta) / d with d = 0.45 s/rad
    d = 0.45
    assert stick_slip_floor(told, ZETA) == pytest.approx(
        math.log(d * told.weakening_n_m / (ZETA + 0.03)) / d
    )
