"""The well description: the paper's constants and validation of bad files."""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from hil.cli import main
from rigkit.well import WellError, load_well, well_toml


def test_default_constants_match_the_paper(well):
    c = well.constants()
    assert round(c.a0, 4) == -3.3645
    assert round(c.a1, 4) == -2.4878
    assert round(c.d, 4) == -0.7396
    assert round(c.b, 4) == 5.8523
    assert round(c.tau, 4) == 0.3719


def test_constants_cli_prints_json(capsys):
    assert main(["constants"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("a0", "a1", "d", "b", "tau", "upsilon", "psi", "pi"):
        assert key in data
    assert round(data["b"], 4) == 5.8523
    assert set(data["units"]) == set(data) - {"units"}
    assert data["units"]["tau"] == "s" and data["units"]["impedance"] == "N m s"


def _default_text() -> str:
    return resources.files("rigkit").joinpath("default_well.toml").read_text()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "well.toml"
    path.write_text(text)
    return path


def test_a_file_with_the_default_values_loads_the_same_well(tmp_path, well):
    assert load_well(_write(tmp_path, _default_text())) == well


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("length_m = 1172.0", "length_m = -1172.0", "string.length_m"),
        ("mu_static = 0.8", "mu_static = 1.2", "bit.mu_static"),
        ("mu_coulomb = 0.5", "mu_coulomb = 0.0", "bit.mu_coulomb"),
        ("mu_coulomb = 0.5", "mu_coulomb = 0.85", "bit.mu_coulomb"),
        ("inertia_kg_m2 = 89.0", "inertia_kg_m2 = nan", "bha.inertia_kg_m2"),
        ("top_damping_n_m_s = 2000.0", "top_damping_n_m_s = 0.0", "string.top_damping_n_m_s"),
        ("radius_m = 0.155575", 'radius_m = "wide"', "bit.radius_m"),
        ("mass_kg = 37278.0", "", "axial.mass_kg"),
        ("mass_kg = 37278.0", "mass_kg = 37278.0\nmass_lb = 1.0", "axial.mass_lb"),
    ],
)
def test_bad_well_files_name_the_field(tmp_path, old, new, field):
    text = _default_text()
    assert old in text
    path = _write(tmp_path, text.replace(old, new))
    with pytest.raises(WellError, match=field.replace(".", r"\.")):
        load_well(path)


def test_unphysical_wells_are_refused_naming_the_key(well):
    # |Upsilon| -> 1 as c_a -> infinity relative to sqrt(I G J): refused by its range first
    with pytest.raises(WellError, match=r"string.top_damping_n_m_s: must lie in \[1e-06, 1e\+07\]"):
        well.with_changes(top_damping_n_m_s=1e300)
    with pytest.raises(WellError, match=r"string\.length_m: must lie in \[0\.1, 15000\]"):
        well.with_changes(length_m=1e7)  # 10 000 km
    # 10 m of a stiff pipe: tau = sqrt(0.095 / (1e12 * 1.19e-5)) * 10 = 0.8935 ms < 1 ms
    with pytest.raises(WellError, match=r"tau = 0\.0008935 s"):
        well.with_changes(length_m=10.0, shear_modulus_pa=1e12)


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(WellError, match="not valid TOML"):
        load_well(_write(tmp_path, "[string\nlength_m = 1"))
    with pytest.raises(WellError, match="cannot read"):
        load_well(tmp_path / "absent.toml")


def test_cli_reports_a_bad_well_with_exit_2(tmp_path, capsys):
    path = _write(tmp_path, _default_text().replace("mu_static = 0.8", "mu_static = 2"))
    assert main(["constants", "--well", str(path)]) == 2
    assert "bit.mu_static" in capsys.readouterr().err


def test_default_toml_is_what_the_paper_prints():
    data = tomllib.loads(_default_text())
    assert data["string"]["length_m"] == 1172.0
    assert data["bit"]["weight_on_bit_n"] == 97347.0
    assert data["axial"]["stiffness_kg_s2"] == 1.55e6


def test_the_open_loop_operating_point_by_hand():
    """T(z*) = c_a (Omega0 - z*) solved by bisection here; a bit the drive cannot break
    free (c_a Omega0 at or below W R mu_s) or a drive at rest or reversed: z* = 0."""
    import math

    from plant_emulator.friction import steady_bit_speed
    from rigkit.well import default_well

    well = default_well()
    c_a = well.top_damping_n_m_s
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static

    def torque(z):
        mu = well.mu_coulomb + (well.mu_static - well.mu_coulomb) * math.exp(
            -well.stribeck_decay * z / well.stribeck_velocity_rad_s
        )
        return well.bit_viscous_damping_n_m_s * z + well.weight_on_bit_n * well.bit_radius_m * mu

    lo, hi = 1e-12, 30.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if torque(mid) - c_a * (30.0 - mid) < 0 else (lo, mid)
    assert steady_bit_speed(well, 30.0) == pytest.approx(lo, abs=1e-10)
    threshold = static / c_a  # 6.06 rad/s on this well
    assert steady_bit_speed(well, threshold) == 0.0  # exactly at static friction: stuck
    assert steady_bit_speed(well, 0.5) == 0.0 and steady_bit_speed(well, 0.0) == 0.0
    assert steady_bit_speed(well, -5.0) == 0.0
    assert steady_bit_speed(well, 1.0001 * threshold) > 0.0
    assert 0.0 < steady_bit_speed(well, 7.0) < 7.0


def test_the_friction_of_another_well_by_hand():
    """(4)-(5) on a well whose numbers are not the paper's (v_f = 2, R_b = 0.2 m), for
    any sign and integers: mu(z) = mu_c + (mu_s - mu_c) exp(-gamma |z| / v_f), T(z) =
    c_b z + W R mu(z) sign(z); the static and Coulomb torques are W R mu_s and W R mu_c."""
    import dataclasses
    import math

    from rigkit.well import default_well, sliding_bit_torque, sliding_friction_coefficient

    well = dataclasses.replace(default_well(), stribeck_velocity_rad_s=2.0, bit_radius_m=0.2)
    wr = well.weight_on_bit_n * 0.2
    for z in (-3, -0.5, 0.25, 1, 4):  # ints too: no integer arithmetic
        mu = well.mu_coulomb + (well.mu_static - well.mu_coulomb) * math.exp(
            -well.stribeck_decay * abs(z) / 2.0
        )
        assert float(sliding_friction_coefficient(well, z)) == pytest.approx(mu, rel=1e-12)
        torque = well.bit_viscous_damping_n_m_s * z + wr * mu * math.copysign(1.0, z)
        assert float(sliding_bit_torque(well, z)) == pytest.approx(torque, rel=1e-12)
    assert float(sliding_bit_torque(well, 0.0)) == 0.0
    c = well.constants()
    assert c.static_torque == pytest.approx(wr * well.mu_static, rel=1e-12)
    assert c.coulomb_torque == pytest.approx(wr * well.mu_coulomb, rel=1e-12)


def test_a_well_written_as_toml_reads_back_the_same_well(tmp_path, well):
    changed = well.with_changes(length_m=2500.0, mu_static=0.7)
    text = well_toml(changed, "My well")
    assert text.splitlines()[0] == "# My well (SI units; each key named with its unit)"
    assert well_toml(well).startswith("# A well (SI units")
    tables = tomllib.loads(text)
    # the tables of the default file, in its order, each opened once
    assert list(tables) == list(tomllib.loads(_default_text()))
    assert sum(line.startswith("[") for line in text.splitlines()) == len(tables)
    (tmp_path / "mine.toml").write_text(text)
    assert load_well(tmp_path / "mine.toml") == changed
