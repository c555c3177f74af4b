"""Well description: the drillstring's physical parameters and the constants derived from them.

A well is read from TOML (``tomllib``); the embedded default is the paper's parameter
table (Saldivar et al., sec. 5).  Precedence: an explicit file replaces the default
whole; there is no merging, so a file must give every key.  Values are validated at
load time and an error names the offending field as ``section.key``.

The derived constants are those of the neutral-type equation (3) and its shifted
form (7)::

    Psi = sqrt(I G J) / I_B,     Upsilon = (c_a - sqrt(I G J)) / (c_a + sqrt(I G J)),
    Pi = 2 Psi c_a / (c_a + sqrt(I G J)),   tau = sqrt(I / (G J)) L,
    a0 = -Psi - c_b / I_B,   a1 = Upsilon c_b / I_B - Upsilon Psi,   d = -Upsilon,   b = Pi.
"""

from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import MISSING, asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from rigkit.settings.declare import SPEC, Spec
from rigkit.settings.errors import SettingsError

DEFAULT_WELL_RESOURCE = "default_well.toml"


class WellError(ValueError):
    """A well description is missing a field or holds an unphysical value."""


TOML_KEY = "toml"  # field metadata: (section, key) of the field in a well file
STRING_MODELS = ("wave", "lumped")


def _declared(
    section: str,
    key: str,
    unit: str,
    help: str,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
) -> Any:  # pragma: no mutate block (runs at import, before any mutant is switched on)
    """A well field: where it stands in the file, its unit, range and meaning."""
    spec = Spec(help, unit, ge=ge, gt=gt, le=le, lt=lt)
    return field(metadata={SPEC: spec, TOML_KEY: (section, key)})


@dataclass(frozen=True)
class Well:
    """Physical parameters of a vertical well (paper, sec. 2 and the table of sec. 5).

    Each field declares its place in a well file, its unit and its range (wide around any
    real well; the table's values sit well inside)."""

    length_m: float = _declared(
        "string",
        "length_m",
        "m",
        "L (the deepest wells are about 12 km; a lab rig's shaft, 0.1 m)",
        ge=0.1,
        le=15_000.0,
    )
    inertia_per_length_kg_m: float = _declared(
        "string",
        "inertia_per_length_kg_m",
        "kg m",
        "I, polar inertia per length",
        ge=1e-12,
        le=10.0,
    )
    polar_moment_m4: float = _declared(
        "string", "polar_moment_m4", "m^4", "J, polar moment of the pipe", ge=1e-16, le=1e-2
    )
    shear_modulus_pa: float = _declared(
        "string", "shear_modulus_pa", "Pa", "G, of the pipe's steel", ge=1e9, le=1e12
    )
    top_damping_n_m_s: float = _declared(
        "string", "top_damping_n_m_s", "N m s", "c_a, local torsion at the top", ge=1e-6, le=1e7
    )
    bha_inertia_kg_m2: float = _declared(
        "bha", "inertia_kg_m2", "kg m^2", "I_B, the lumped bottom-hole assembly", ge=1e-7, le=1e5
    )
    bit_radius_m: float = _declared("bit", "radius_m", "m", "R_b", ge=0.001, le=1.0)
    weight_on_bit_n: float = _declared("bit", "weight_on_bit_n", "N", "W_ob", ge=0.01, le=5e6)
    bit_viscous_damping_n_m_s: float = _declared(
        "bit", "viscous_damping_n_m_s", "N m s", "c_b", ge=0.0, le=1e6
    )
    mu_static: float = _declared("bit", "mu_static", "", "mu_sb", gt=0.0, lt=1.0)
    mu_coulomb: float = _declared("bit", "mu_coulomb", "", "mu_cb (at most mu_sb)", gt=0.0, lt=1.0)
    stribeck_decay: float = _declared("bit", "stribeck_decay", "", "gamma_b", gt=0.0, lt=1.0)
    stribeck_velocity_rad_s: float = _declared(
        "bit", "stribeck_velocity_rad_s", "rad/s", "v_f", ge=1e-3, le=100.0
    )
    axial_mass_kg: float = _declared("axial", "mass_kg", "kg", "m_0", ge=1.0, le=1e7)
    axial_damping_kg_s: float = _declared("axial", "damping_kg_s", "kg/s", "c_0", ge=1e-3, le=1e9)
    axial_stiffness_kg_s2: float = _declared(
        "axial", "stiffness_kg_s2", "kg/s^2", "k_0", ge=1.0, le=1e11
    )
    bit_geometry_per_m: float = _declared(
        "axial", "bit_geometry_per_m", "1/m", "mu_1", ge=0.0, le=1e5
    )
    rate_of_penetration_m_s: float = _declared(
        "axial", "rate_of_penetration_m_s", "m/s", "ROP", ge=0.0, le=1.0
    )
    string_model: str = field(
        default="wave",
        metadata={
            SPEC: Spec(
                "the string: the paper's travelling waves (3), or one lumped torsional mode "
                "(short and lab strings; optional, wave when absent)",
                choices=STRING_MODELS,
            ),
            TOML_KEY: ("string", "model"),
        },
    )

    @property
    def lumped(self) -> bool:
        return self.string_model == "lumped"

    def constants(self) -> DerivedConstants:
        """Constants of equations (3) and (7) for this well."""
        return DerivedConstants.from_well(self)

    def with_changes(self, **changes: float | str) -> Well:
        """A copy with some parameters replaced, validated like a loaded well."""
        values = asdict(self)
        values.update(changes)
        well = Well(**values)
        validate_well(well)
        return well


# (section, key in TOML) -> dataclass field, read off the declarations
_TOML_LAYOUT: dict[tuple[str, str], str] = {f.metadata[TOML_KEY]: f.name for f in fields(Well)}
_TOML_NAME = {field: f"{section}.{key}" for (section, key), field in _TOML_LAYOUT.items()}
NUMERIC_FIELDS = tuple(f.name for f in fields(Well) if f.type in ("float", float))
OPTIONAL_FIELDS = {f.name: f.default for f in fields(Well) if f.default is not MISSING}
WELL_KEYS: dict[str, str] = {
    f"{section}.{key}": name for (section, key), name in _TOML_LAYOUT.items()
}
TAU_RANGE_S = (1e-3, 60.0)  # the wave's travel time: the grid step and the history size
LUMPED_TAU_MIN_S = 1e-5  # a lumped string's: only the grid step (tau / 2 at least) follows it


def with_keys(well: Well, values: dict[str, float]) -> Well:
    """A copy with the fields named as a well file names them (``bit.mu_static``) replaced,
    validated like a loaded well."""
    unknown = sorted(set(values) - set(WELL_KEYS))
    if unknown:
        raise WellError(f"unknown well key {unknown[0]!r} (one of {', '.join(WELL_KEYS)})")
    return well.with_changes(**{WELL_KEYS[key]: value for key, value in values.items()})


def well_value(well: Well, key: str) -> float:
    """The field a well file names ``key`` (``bit.mu_static``)."""
    return float(getattr(well, WELL_KEYS[key]))


def validate_well(well: Well) -> None:
    """Raise :class:`WellError` naming the first field that is not physical."""
    if well.string_model not in STRING_MODELS:
        raise WellError(
            f"string.model: expected one of {', '.join(STRING_MODELS)}, got {well.string_model!r}"
        )
    for f in fields(well):
        if f.name not in NUMERIC_FIELDS:
            continue
        value = getattr(well, f.name)
        name = _TOML_NAME[f.name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise WellError(f"{name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise WellError(f"{name}: must be finite, got {value!r}")
        try:
            f.metadata[SPEC].check(name, value)
        except SettingsError as exc:
            raise WellError(str(exc)) from None
    if well.mu_coulomb > well.mu_static:
        raise WellError(
            f"bit.mu_coulomb: Coulomb friction {well.mu_coulomb} exceeds static friction "
            f"{well.mu_static} (eq. (5) needs mu_cb <= mu_sb)"
        )
    constants = DerivedConstants.from_well(well)
    shortest = LUMPED_TAU_MIN_S if well.lumped else TAU_RANGE_S[0]
    if not shortest <= constants.tau <= TAU_RANGE_S[1]:
        raise WellError(
            f"string.length_m: the torsional travel time tau = {constants.tau:.4g} s must lie "
            f"in [{shortest:g}, {TAU_RANGE_S[1]:g}] s"
            + ("" if well.lumped else ' (string.model = "lumped" takes shorter strings)')
        )
    upsilon = constants.upsilon
    if not abs(upsilon) < 1.0:
        raise WellError(
            f"string.top_damping_n_m_s: |Upsilon| = {abs(upsilon):.6g} >= 1, the difference "
            "operator of (3) is not stable"
        )


def well_from_mapping(data: dict[str, Any], source: str = "<mapping>") -> Well:
    """Build and validate a well from parsed TOML sections."""
    known_sections = {section for section, _ in _TOML_LAYOUT}
    for section, body in data.items():
        if section not in known_sections:
            raise WellError(f"{source}: unknown section [{section}]")
        if not isinstance(body, dict):
            raise WellError(f"{source}: [{section}] must be a table")
        for key in body:
            if (section, key) not in _TOML_LAYOUT:
                raise WellError(f"{source}: unknown field {section}.{key}")
    values: dict[str, Any] = {}
    for (section, key), field_name in _TOML_LAYOUT.items():
        try:
            values[field_name] = data[section][key]
        except KeyError:
            if field_name in OPTIONAL_FIELDS:
                continue
            raise WellError(f"{source}: missing field {section}.{key}") from None
    well = Well(**values)
    try:
        validate_well(well)
    except WellError as exc:
        raise WellError(f"{source}: {exc}") from None
    return well


def load_well(path: str | Path | None = None) -> Well:
    """Load a well from a TOML file, or the paper's default well when ``path`` is None."""
    if path is None:
        text = resources.files("rigkit").joinpath(DEFAULT_WELL_RESOURCE).read_text()
        source = "default well"
    else:
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise WellError(f"{path}: cannot read well file: {exc.strerror}") from None
        source = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise WellError(f"{source}: not valid TOML: {exc}") from None
    return well_from_mapping(data, source)


def well_toml(well: Well, title: str = "A well") -> str:
    """The well as a TOML file :func:`load_well` reads back to the same well."""
    lines = [f"# {title} (SI units; each key named with its unit)"]
    tables: dict[str, list[str]] = {}
    for f in fields(well):
        table, key = f.metadata[TOML_KEY]
        value = getattr(well, f.name)
        shown = f'"{value}"' if isinstance(value, str) else repr(value)
        tables.setdefault(table, []).append(f"{key} = {shown}")
    for table, entries in tables.items():
        lines += ["", f"[{table}]", *entries]
    return "\n".join(lines) + "\n"


def sliding_friction_coefficient(well: Well, z: np.ndarray | float) -> np.ndarray:
    """mu_b(z) of (5)."""
    speed = np.abs(np.asarray(z, dtype=float))
    decay = np.exp(-well.stribeck_decay * speed / well.stribeck_velocity_rad_s)
    return well.mu_coulomb + (well.mu_static - well.mu_coulomb) * decay


def sliding_bit_torque(well: Well, z: np.ndarray | float) -> np.ndarray:
    """T(z) of (4) for a sliding bit (sign(0) = 0)."""
    z_arr = np.asarray(z, dtype=float)
    dry = well.weight_on_bit_n * well.bit_radius_m * sliding_friction_coefficient(well, z_arr)
    return well.bit_viscous_damping_n_m_s * z_arr + dry * np.sign(z_arr)


@functools.cache
def default_well() -> Well:
    """The paper's parameter table."""
    return load_well(None)


def first_torsional_mode(well: Well) -> float:
    """The first torsional mode [rad/s] of the string with the top held and the BHA free.

    The string (delay tau, impedance zeta) with the lumped BHA inertia I_B at the bit has
    its lowest natural frequency at the first root of tan(w tau) = Psi / w, Psi = zeta / I_B
    (the top clamped: the velocity source of (6)).  On the paper's well it is 2.504 rad/s
    (0.398 Hz), well below 1/(4 tau) because I_B is comparable to the string's I L.
    A lumped string's is its one mode, sqrt(k / I_eq), k = G J / L, I_eq = I_B + I L / 3.
    """
    if well.lumped:
        stiffness = well.shear_modulus_pa * well.polar_moment_m4 / well.length_m
        inertia = well.bha_inertia_kg_m2 + well.inertia_per_length_kg_m * well.length_m / 3.0
        return math.sqrt(stiffness / inertia)
    c = well.constants()
    lo, hi = 1e-9, 0.5 * math.pi / c.tau * (1.0 - 1e-12)
    for _ in range(200):  # tan(w tau) - Psi / w rises from -inf to +inf on (0, pi / 2 tau)
        mid = 0.5 * (lo + hi)
        if math.tan(mid * c.tau) - c.psi / mid > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class DerivedConstants:
    """Constants of the neutral-type model (3) and its shifted form (7).

    ``impedance`` is sqrt(I G J), the torsional characteristic impedance of the string;
    ``top_transmission`` is c_a / (c_a + sqrt(I G J)), the share of the top-drive speed
    launched into the downgoing wave; ``static_torque`` and ``coulomb_torque`` are
    W_ob R_b mu_sb and W_ob R_b mu_cb.
    """

    impedance: float
    psi: float
    upsilon: float
    pi: float
    tau: float
    a0: float
    a1: float
    d: float
    b: float
    top_transmission: float
    static_torque: float
    coulomb_torque: float

    @classmethod
    def from_well(cls, well: Well) -> DerivedConstants:
        gj = well.shear_modulus_pa * well.polar_moment_m4
        impedance = math.sqrt(well.inertia_per_length_kg_m * gj)
        c_a = well.top_damping_n_m_s
        psi = impedance / well.bha_inertia_kg_m2
        upsilon = (c_a - impedance) / (c_a + impedance)
        pi = 2.0 * psi * c_a / (c_a + impedance)
        tau = math.sqrt(well.inertia_per_length_kg_m / gj) * well.length_m
        c_b_over_ib = well.bit_viscous_damping_n_m_s / well.bha_inertia_kg_m2
        wr = well.weight_on_bit_n * well.bit_radius_m
        return cls(
            impedance=impedance,
            psi=psi,
            upsilon=upsilon,
            pi=pi,
            tau=tau,
            a0=-psi - c_b_over_ib,
            a1=upsilon * c_b_over_ib - upsilon * psi,
            d=-upsilon,
            b=pi,
            top_transmission=c_a / (c_a + impedance),
            static_torque=wr * well.mu_static,
            coulomb_torque=wr * well.mu_coulomb,
        )

    UNITS: ClassVar[dict[str, str]] = {
        "impedance": "N m s",
        "psi": "1/s",
        "upsilon": "-",
        "pi": "1/s",
        "tau": "s",
        "a0": "1/s",
        "a1": "1/s",
        "d": "-",
        "b": "1/s",
        "top_transmission": "-",
        "static_torque": "N m",
        "coulomb_torque": "N m",
    }

    def as_dict(self) -> dict[str, float]:
        return asdict(self)
