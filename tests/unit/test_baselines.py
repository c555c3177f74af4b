"""The industrial baselines: tuning rules in the well's own quantities, checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.laws import LAWS, LawInputs
from controller.laws.settings import LawSettings
from controller.safety import SafetySettings
from plant_emulator.stepper import DrillstringStepper
from rigkit.settings import SettingsError
from rigkit.well import default_well, first_torsional_mode

WELL = default_well()
ZETA = math.sqrt(
    WELL.inertia_per_length_kg_m * WELL.shear_modulus_pa * WELL.polar_moment_m4
)  # sqrt(I G J)
C_A = WELL.top_damping_n_m_s
UPSILON = (C_A - ZETA) / (C_A + ZETA)
TRANSMISSION = C_A / (C_A + ZETA)
DT = 0.01


def _law(mode, setpoint=5.0, well=WELL, **tuning):
    settings = LawSettings(mode=mode, setpoint=setpoint, tunings={mode: tuning})
    return settings.build(SafetySettings(), well)


def test_the_first_torsional_mode_solves_the_characteristic_equation():
    """The issue's figure: 0.398 Hz, not 1/(4 tau) = 0.672 Hz (the BHA inertia matters)."""
    w = first_torsional_mode(WELL)
    tau = WELL.length_m * math.sqrt(
        WELL.inertia_per_length_kg_m / (WELL.shear_modulus_pa * WELL.polar_moment_m4)
    )
    assert w / (2 * math.pi) == pytest.approx(0.398, abs=0.001)
    assert math.tan(w * tau) == pytest.approx(ZETA / WELL.bha_inertia_kg_m2 / w, rel=1e-9)
    assert pytest.approx(299.4, abs=0.05) == ZETA


def test_softspeed_is_a_pi_torque_on_the_string_top_speed():
    law = _law("softspeed")
    law.start(5.0, LawInputs(math.nan, math.nan, 5.0, 0.0, DT))
    # string top 0.2 slow, no torque yet: T_d = 1.5 zeta 0.2 + 0.2 zeta w1 0.2 dt
    target = law.step(LawInputs(math.nan, math.nan, 4.8, 0.0, DT)).target
    torque = 1.5 * ZETA * 0.2 + C_A * (5.0 - 5.0)  # integrator: bumpless at engagement
    assert target == pytest.approx(4.8 + torque / C_A, rel=1e-9)
    second = law.step(LawInputs(math.nan, math.nan, 4.8, 0.0, DT)).target
    integral = 0.2 * ZETA * first_torsional_mode(WELL) * 0.2 * DT
    assert second - target == pytest.approx(integral / C_A, rel=1e-9)


def test_softtorque_feeds_back_the_torque_above_its_low_pass():
    law = _law("softtorque", trim_rate=0.0)
    law.start(8.0, LawInputs(math.nan, math.nan, 5.0, 6000.0, DT))
    target = law.step(LawInputs(math.nan, math.nan, 5.0, 7000.0, DT)).target
    k = 0.5 * (1.0 / ZETA - 1.0 / C_A)
    high_pass = 1000.0 * (1.0 - DT / (10.0 + DT))
    assert target == pytest.approx(8.0 - k * high_pass, rel=1e-9)


def test_ztorque_with_full_gain_absorbs_the_up_going_wave_of_the_plant():
    """gain 1, a long high-pass: the top drive cancels the reflection -Upsilon phi' of (2),
    so the down-going wave leaving the top no longer carries what came up."""
    law = _law("ztorque", gain=1.0, hp_time_s=3600.0, trim_rate=0.0)
    law.start(5.0, LawInputs(math.nan, math.nan, 5.0, 0.0, DT))
    up = 1.3  # rad/s of up-going wave above the steady state
    v, torque = 5.0 + up, -ZETA * up  # a pure up-going wave: v = phi', S = -zeta phi'
    target = law.step(LawInputs(math.nan, math.nan, v, torque, DT)).target
    down = -UPSILON * up + TRANSMISSION * (target - 5.0)  # BC (2) with the source (6)
    assert abs(down) < 1e-5 * up


def test_the_surface_wave_decomposition_is_exact_in_the_plant():
    """(v - S / zeta) / 2 at the top is the up-going wave the kernel carries."""
    stepper = DrillstringStepper(WELL, 10.0)
    rng = np.random.default_rng(3)
    worst = 0.0
    for k in range(3000):
        expected = stepper.upgoing_next()
        s = stepper.step(10.0 + 3.0 * math.sin(k * 0.01) + rng.normal(0.0, 0.1))
        measured = 0.5 * (s.surface_speed - s.surface_torque / ZETA)
        worst = max(worst, abs(measured - expected))
    assert worst < 1e-9


def test_a_tuning_rule_undefined_for_the_well_names_the_field():
    soft_top = WELL.with_changes(top_damping_n_m_s=0.5 * ZETA)
    with pytest.raises(SettingsError, match=r"string\.top_damping_n_m_s: .*softtorque"):
        _law("softtorque", well=soft_top)


@pytest.mark.parametrize(
    ("mode", "key", "value", "bound"),
    [
        ("ztorque", "gain", 2.5, r"\(0, 2\)"),
        ("softtorque", "k_factor", 0.0, r"\(0, 2\]"),
        ("softspeed", "p_factor", -1.0, r"\(0, 10\]"),
        ("stiff_trim", "trim_rate", 9.0, r"\[0, 5\]"),
        ("product", "preload", 1.5, r"\[0, 1\]"),
    ],
)
def test_a_tuning_outside_its_range_names_the_bound(mode, key, value, bound):
    with pytest.raises(SettingsError, match=rf"law\.{mode}\.{key}: must lie in {bound}"):
        _law(mode, **{key: value})


def test_the_product_bandwidth_is_bounded_by_the_delay():
    tau = WELL.constants().tau
    bound = r"law\.product\.bandwidth: .*stable bound .*0\.9 / \(2 tau\)"
    with pytest.raises(SettingsError, match=bound):
        _law("product", bandwidth=1.0 / tau)


def test_every_baseline_reads_surface_signals_only():
    for name in ("stiff", "stiff_trim", "softtorque", "softspeed", "ztorque"):
        assert not LAWS[name].reads_bit_speed
    for name in ("stiff_trim", "softtorque", "softspeed", "ztorque", "product"):
        assert LAWS[name].reads_surface
