"""The well's derived quantities against independent computations, and its validation at
each boundary: the first torsional mode against a lumped-mass eigenvalue problem, the
friction law (4)-(5) by hand on a well with v_f != 1, the dry torques, and the ranges a
well file must respect (and the file named in every refusal)."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest
from scipy.linalg import eigh

from rigkit.well import (
    Well,
    WellError,
    default_well,
    first_torsional_mode,
    load_well,
    sliding_bit_torque,
    sliding_friction_coefficient,
    validate_well,
    well_from_mapping,
)

WELL = default_well()
OTHER = WELL.with_changes(
    length_m=2400.0,
    bha_inertia_kg_m2=40.0,
    stribeck_velocity_rad_s=2.0,
    bit_radius_m=0.1,
    weight_on_bit_n=120_000.0,
    mu_static=0.6,
    mu_coulomb=0.4,
)
# a long string on a heavy BHA: the first mode far below 1 rad/s
SLOW = WELL.with_changes(length_m=6000.0, bha_inertia_kg_m2=1000.0)


def _lumped_first_mode(well: Well, segments: int = 400) -> float:
    """The string as ``segments`` lumped inertias on torsional springs, the top clamped
    (the velocity source of (6)) and the BHA inertia at the bottom: the lowest natural
    frequency of K x = w^2 M x."""
    h = well.length_m / segments
    spring = well.shear_modulus_pa * well.polar_moment_m4 / h
    inertia = well.inertia_per_length_kg_m * h
    n = segments  # nodes 1..n; node 0 is the clamped top
    k = np.zeros((n, n))
    for i in range(n):
        k[i, i] += spring  # the spring above node i
        if i + 1 < n:
            k[i, i] += spring
            k[i, i + 1] = k[i + 1, i] = -spring
    m = np.full(n, inertia)
    m[-1] = 0.5 * inertia + well.bha_inertia_kg_m2
    return float(math.sqrt(eigh(k, np.diag(m), eigvals_only=True, subset_by_index=[0, 0])[0]))


@pytest.mark.parametrize("well", [WELL, OTHER, SLOW], ids=["paper", "other", "slow"])
def test_the_first_torsional_mode_is_the_lumped_strings_lowest_frequency(well):
    assert first_torsional_mode(well) == pytest.approx(_lumped_first_mode(well), rel=1e-4)


def test_the_paper_wells_first_mode():
    assert first_torsional_mode(WELL) == pytest.approx(2.504, abs=5e-4)


@pytest.mark.parametrize("well", [WELL, OTHER], ids=["paper", "other"])
def test_the_first_mode_solves_its_characteristic_equation_to_the_last_digits(well):
    c = well.constants()
    w = first_torsional_mode(well)
    assert 0.0 < w * c.tau < 0.5 * math.pi
    assert math.tan(w * c.tau) == pytest.approx(c.psi / w, rel=1e-10)


def test_the_dry_torques_are_the_weight_on_bit_radius_and_friction():
    c = OTHER.constants()
    assert c.static_torque == pytest.approx(120_000.0 * 0.1 * 0.6, rel=1e-12)
    assert c.coulomb_torque == pytest.approx(120_000.0 * 0.1 * 0.4, rel=1e-12)


def test_friction_of_a_well_with_v_f_two_by_hand():
    # mu(z) = mu_c + (mu_s - mu_c) exp(-gamma |z| / v_f), gamma = 0.9, v_f = 2
    for z in (1.0, -1.0, 4.0):
        expected = 0.4 + 0.2 * math.exp(-0.9 * abs(z) / 2.0)
        assert float(sliding_friction_coefficient(OTHER, z)) == pytest.approx(expected, rel=1e-12)
        torque = 0.03 * z + 120_000.0 * 0.1 * expected * math.copysign(1.0, z)
        assert float(sliding_bit_torque(OTHER, z)) == pytest.approx(torque, rel=1e-12)


def test_a_bit_at_rest_has_no_sliding_torque_and_integer_speeds_are_speeds():
    assert float(sliding_bit_torque(WELL, 0.0)) == 0.0
    torques = sliding_bit_torque(WELL, [0, 1, -2])
    assert torques.dtype == np.float64
    assert torques[1] == pytest.approx(float(sliding_bit_torque(WELL, 1.0)), rel=1e-15)
    assert torques[2] == pytest.approx(-float(sliding_bit_torque(WELL, 2.0)), rel=1e-15)


# --- validation at each boundary -----------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mu_static", 1.0, r"bit\.mu_static: must lie in \(0, 1\), got 1\.0"),
        ("mu_coulomb", 0.0, r"bit\.mu_coulomb: must lie in \(0, 1\), got 0\.0"),
        ("stribeck_decay", 1.0, r"bit\.stribeck_decay: must lie in \(0, 1\)"),
        ("bit_viscous_damping_n_m_s", -1e-9, r"bit\.viscous_damping_n_m_s: must lie in \[0, "),
        ("bha_inertia_kg_m2", 0.0, r"bha\.inertia_kg_m2: must lie in \[1e-07, .*got 0\.0"),
        ("top_damping_n_m_s", -1.0, r"string\.top_damping_n_m_s: must lie in \[1e-06, "),
    ],
)
def test_each_kind_of_field_refuses_just_past_its_bound(field, value, message):
    with pytest.raises(WellError, match=message):
        validate_well(_unvalidated(WELL, **{field: value}))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("bit_viscous_damping_n_m_s", 0.0),  # may be 0
        ("rate_of_penetration_m_s", 0.0),
        ("bit_geometry_per_m", 0.0),
        ("mu_coulomb", 0.8),  # equal to mu_static: the Stribeck term vanishes, allowed
        ("mu_static", 0.999),
        ("stribeck_decay", 1e-6),
    ],
)
def test_values_at_the_bounds_are_accepted(field, value):
    validate_well(_unvalidated(WELL, **{field: value}))


def test_coulomb_above_static_friction_is_refused_with_the_equation():
    with pytest.raises(WellError, match=r"bit\.mu_coulomb: .*\(eq\. \(5\) needs mu_cb <= mu_sb\)"):
        validate_well(_unvalidated(WELL, mu_coulomb=0.81))


def test_a_travel_time_outside_its_range_gives_the_range():
    # tau = L / sqrt(G / I): a 10 m string of a very stiff, light steel is under 1 ms
    short = _unvalidated(WELL, length_m=10.0, shear_modulus_pa=1e12, inertia_per_length_kg_m=1e-4)
    with pytest.raises(WellError, match=r"tau = .* must lie in \[0\.001, 60\] s"):
        validate_well(short)


def _unvalidated(well: Well, **changes: float) -> Well:
    values = {f: getattr(well, f) for f in well.__dataclass_fields__}
    values.update(changes)
    return Well(**values)


def test_every_refusal_of_a_file_names_the_file(tmp_path):
    text = resources.files("rigkit").joinpath("default_well.toml").read_text()
    for body, says in (
        (text + "\n[pump]\nrate = 1\n", "unknown section [pump]"),
        ("bit = 3\n" + text.replace("[bit]\n", "[bitx]\n"), "[bit] must be a table"),
        (text.replace("mu_static = 0.8", "mu_static = 1.5"), "bit.mu_static: must lie in"),
    ):
        path = tmp_path / "w.toml"
        path.write_text(body)
        with pytest.raises(WellError) as refused:
            load_well(path)
        assert str(refused.value).startswith(f"{path}: ")
        assert says in str(refused.value)


def test_the_default_well_names_itself_in_a_refusal(monkeypatch):
    import rigkit.well as well_module

    original = well_module.well_from_mapping
    seen = []

    def spy(data, source="<mapping>"):
        seen.append(source)
        return original(data, source)

    monkeypatch.setattr(well_module, "well_from_mapping", spy)
    load_well(None)
    assert seen == ["default well"]


@pytest.mark.parametrize(
    ("length", "modulus", "polar", "inertia", "tau"),
    [(10.0, 1e10, 1e-4, 1e-2, 1e-3), (15_000.0, 1e9, 1e-4, 1.6, 60.0)],
    ids=["shortest", "longest"],
)
def test_travel_times_exactly_at_the_range_ends_are_accepted(length, modulus, polar, inertia, tau):
    # tau = L / sqrt(G J / I): 10 / 10^4 and 15000 / 250, exact in floating point
    well = _unvalidated(
        WELL,
        length_m=length,
        shear_modulus_pa=modulus,
        polar_moment_m4=polar,
        inertia_per_length_kg_m=inertia,
    )
    assert well.constants().tau == tau
    validate_well(well)


def test_a_mapping_without_a_source_is_named_as_a_mapping():
    with pytest.raises(WellError, match=r"^<mapping>: unknown section \[pump\]$"):
        well_from_mapping({"pump": {}})


def test_a_light_bit_slides_below_one_rad_s_where_torque_balances_the_string():
    from plant_emulator.friction import steady_bit_speed

    light = WELL.with_changes(weight_on_bit_n=1_000.0)  # static torque 124 N m < c_a * 0.9
    z = steady_bit_speed(light, 0.9)
    assert 0.0 < z < 0.9
    # T(z*) = c_a (Omega0 - z*): the bit's torque is what the string transmits
    assert float(sliding_bit_torque(light, z)) == pytest.approx(2_000.0 * (0.9 - z), rel=1e-9)
    assert steady_bit_speed(light, 0.0) == 0.0
