"""The cases of ``stickslip compare``: what each changes in the plant, and what the law is
told of it.

A case takes the well the user gives (the nominal well) and returns the plant's well, the
well the law is told (its estimate: what a rig would know), and the tables laid over the
run.  The law is never told what only the plant knows:

* ``nominal``: the plant is the nominal well, and the law told so;
* ``wob0.7``/``wob1.3``: the weight on bit scaled; the law keeps the nominal well;
* ``len0.9``/``len1.1``: the string 10 % shorter or longer than the law's well says (its
  tau, impedance and first mode are off with it);
* ``len2``/``len4``: a string two or four times as long, and the law told so (a rig knows
  its string): the tuning rule on a long well;
* ``tauhat0.9``/``tauhat1.1``: the law's delay estimate off by 10 %;
* ``estimate_off``: the law's well with tau 10 % long and impedance 10 % low (the
  inertia and shear modulus of its estimate off, the plant's as they are);
* ``fric_flat``/``fric_steep``: the bit's friction (4)-(5) at the ends of the published
  range (mu_coulomb / mu_static 0.8 with a fast Stribeck decay, 0.4 with a slow one);
  the law keeps the nominal friction;
* ``wob_step``: the weight on bit 40 % up at 30 s of a 90 s run (``[[formation]]``);
* ``dist_paper``: the paper's disturbance (|omega| <= 0.894 rad/s^2), ``dist_big`` ten
  times that;
* ``noise``: white noise on the surface sensors at a rig's level (0.05 rad/s, 150 N m);
* ``inertia``: a top drive with inertia (2900 kg m^2) and its own speed loop
  (:class:`plant_emulator.top_drive.TopDriveSettings`), a motor with torque to spare;
* ``tlim``: the same drive with its motor torque limit at twice the bit's static friction
  torque; the rig engineer knows the limit and the speed loop's bandwidth, and the law
  is given its copy (``[law] drive_torque_limit_n_m``, ``drive_bandwidth_rad_s``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from plant_emulator.top_drive import TopDriveSettings
from rigkit.well import Well

PAPER_DISTURBANCE = 0.894  # rad/s^2, the bound of the paper's figures
DRIVE_INERTIA_KG_M2 = 2900.0
TORQUE_LIMIT_STATIC_RATIO = 2.0
SURFACE_SPEED_NOISE_RAD_S = 0.05  # about 0.5 rpm: a rig's encoder after its filter
SURFACE_TORQUE_NOISE_N_M = 150.0  # about 1 % of the paper's static friction torque
WOB_STEP = 1.4
WOB_STEP_AT_S = 30.0
WOB_STEP_DURATION_S = 90.0


@dataclass(frozen=True)
class CaseSetup:
    plant_well: Well
    law_well: Well
    tables: dict[str, Any] = field(default_factory=dict)
    duration_s: float | None = None  # None: compare's own


Case = Callable[[Well], CaseSetup]


def _plant_scaled(field_name: str, factor: float, law_told: bool = False) -> Case:
    """The plant's well with one field scaled; the law told the nominal well, or the
    scaled one when ``law_told``."""

    def case(well: Well) -> CaseSetup:
        plant = well.with_changes(**{field_name: getattr(well, field_name) * factor})
        return CaseSetup(plant, plant if law_told else well)

    return case


def _tau_estimate(factor: float) -> Case:
    def case(well: Well) -> CaseSetup:
        return CaseSetup(well, well, {"law": {"tau": factor * well.constants().tau}})

    return case


def _estimate_off(well: Well) -> CaseSetup:
    """tau = L sqrt(I / (G J)) and zeta = sqrt(I G J) (sec. 2): I x 1.1 x 0.9 and
    G x 0.9 / 1.1 make the estimate's tau 10 % longer and its zeta 10 % lower."""
    estimate = well.with_changes(
        inertia_per_length_kg_m=well.inertia_per_length_kg_m * 1.1 * 0.9,
        shear_modulus_pa=well.shear_modulus_pa * 0.9 / 1.1,
    )
    return CaseSetup(well, estimate)


def _friction(mu_static: float, ratio: float, decay_s_rad: float) -> Case:
    """The plant's bit on another friction shape: mu_sb, mu_cb / mu_sb and gamma_b / v_f."""

    def case(well: Well) -> CaseSetup:
        velocity = 0.9 / decay_s_rad  # gamma_b 0.9 as in the paper's table
        plant = well.with_changes(
            mu_static=mu_static,
            mu_coulomb=ratio * mu_static,
            stribeck_decay=0.9,
            stribeck_velocity_rad_s=velocity,
        )
        return CaseSetup(plant, well)

    return case


def _disturbed(bound: float) -> Case:
    def case(well: Well) -> CaseSetup:
        return CaseSetup(well, well, {"scenario": {"disturbance": bound}})

    return case


def _noise(well: Well) -> CaseSetup:
    surface = {
        "speed_noise_rad_s": SURFACE_SPEED_NOISE_RAD_S,
        "torque_noise_n_m": SURFACE_TORQUE_NOISE_N_M,
        "seed": 7,
    }
    return CaseSetup(well, well, {"surface": surface})


def _wob_step(well: Well) -> CaseSetup:
    step = {"at_s": WOB_STEP_AT_S, "weight_on_bit_n": WOB_STEP * well.weight_on_bit_n}
    return CaseSetup(well, well, {"formation": [step]}, duration_s=WOB_STEP_DURATION_S)


def _inertia(well: Well) -> CaseSetup:
    return CaseSetup(well, well, {"top_drive": {"inertia_kg_m2": DRIVE_INERTIA_KG_M2}})


def _torque_limited(well: Well) -> CaseSetup:
    limit = TORQUE_LIMIT_STATIC_RATIO * well.constants().static_torque
    bandwidth = TopDriveSettings().bandwidth_rad_s
    drive = {"inertia_kg_m2": DRIVE_INERTIA_KG_M2, "torque_limit_n_m": limit}
    told = {"drive_torque_limit_n_m": limit, "drive_bandwidth_rad_s": bandwidth}
    return CaseSetup(well, well, {"top_drive": drive, "law": told})


CASES: dict[str, Case] = {
    "nominal": lambda well: CaseSetup(well, well),
    "wob0.7": _plant_scaled("weight_on_bit_n", 0.7),
    "wob1.3": _plant_scaled("weight_on_bit_n", 1.3),
    "len0.9": _plant_scaled("length_m", 0.9),
    "len1.1": _plant_scaled("length_m", 1.1),
    "len2": _plant_scaled("length_m", 2.0, law_told=True),
    "len4": _plant_scaled("length_m", 4.0, law_told=True),
    "tauhat0.9": _tau_estimate(0.9),
    "tauhat1.1": _tau_estimate(1.1),
    "estimate_off": _estimate_off,
    "fric_flat": _friction(0.5, 0.8, 1.5),
    "fric_steep": _friction(0.9, 0.4, 0.3),
    "wob_step": _wob_step,
    "dist_paper": _disturbed(PAPER_DISTURBANCE),
    "dist_big": _disturbed(10.0 * PAPER_DISTURBANCE),
    "noise": _noise,
    "inertia": _inertia,
    "tlim": _torque_limited,
}
