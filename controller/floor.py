"""The stick-slip floor: where the bit's own motion turns unstable, whatever the top does.

The bit sees the string as a damper of impedance zeta (the wave of (3) leaving it carries
zeta z away) and its friction (4)-(5) sliding, T(z) = c_b z + T_c + T_w exp(-d z) with
T_c = W_ob R_b mu_cb, T_w = W_ob R_b (mu_sb - mu_cb), d = gamma_b / v_f.  Linearised about
a sliding speed z, the bit's damping is zeta + T'(z) = zeta + c_b - d T_w exp(-d z): it
turns negative, and the bit stick-slips, below

    z_floor = ln(d T_w / (zeta + c_b)) / d          (0 where d T_w <= zeta + c_b).

T_w grows with the weight on bit, so the same condition read the other way gives the
highest WOB at which a request z_r can still be held:

    W_max = W_ob (zeta + c_b) exp(d z_r) / (d T_w).

On the paper's well the floor is 2.90 rad/s (2.51 at 0.7 W_ob, 3.20 at 1.3 W_ob).  The
controller evaluates both on its own estimate of the friction (the curve it has measured,
:mod:`controller.friction_map`, on the told well's shape until the bit has shown its
slope), never on the plant's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from rigkit.well import Well

CURVE_FRACTIONS = tuple(0.25 + 0.125 * k for k in range(15))  # of the WOB: 0.25 to 2


@dataclass(frozen=True)
class FrictionEstimate:
    """The bit's sliding friction as a law knows it: T(z) = c_b z + T_c + T_w exp(-d z),
    at the weight on bit ``weight_on_bit_n`` it was read at."""

    coulomb_n_m: float  # T_c
    weakening_n_m: float  # T_w: the static torque above the Coulomb level
    decay_s_per_rad: float  # d = gamma_b / v_f
    viscous_n_m_s: float  # c_b
    weight_on_bit_n: float


def told_friction(well: Well) -> FrictionEstimate:
    """The friction (4)-(5) of ``well`` as it is written."""
    terms = well.constants()
    return FrictionEstimate(
        terms.coulomb_torque,
        terms.static_torque - terms.coulomb_torque,
        well.stribeck_decay / well.stribeck_velocity_rad_s,
        well.bit_viscous_damping_n_m_s,
        well.weight_on_bit_n,
    )


def stick_slip_floor(friction: FrictionEstimate, impedance: float) -> float:
    """The lowest bit speed [rad/s] at which the bit's damping zeta + T'(z) is positive."""
    damping = impedance + friction.viscous_n_m_s
    pull = friction.decay_s_per_rad * friction.weakening_n_m
    if pull <= damping or friction.decay_s_per_rad <= 0.0:
        return 0.0
    return math.log(pull / damping) / friction.decay_s_per_rad


def well_floor(well: Well) -> float:
    """The floor of ``well`` as it is written: its own friction, its own impedance."""
    return stick_slip_floor(told_friction(well), well.constants().impedance)


def max_wob_for_request(friction: FrictionEstimate, impedance: float, request: float) -> float:
    """The highest weight on bit [N] at which ``request`` [rad/s] is above the floor
    (infinite for a friction without Stribeck weakening)."""
    pull = friction.decay_s_per_rad * friction.weakening_n_m
    if pull <= 0.0:
        return math.inf
    damping = impedance + friction.viscous_n_m_s
    exponent = min(friction.decay_s_per_rad * request, 700.0)  # exp stays finite
    return friction.weight_on_bit_n * damping * math.exp(exponent) / pull


def at_weight_on_bit(friction: FrictionEstimate, weight_on_bit_n: float) -> FrictionEstimate:
    """The same friction at another weight on bit: T_c and T_w scale with it (4)-(5)."""
    scale = weight_on_bit_n / friction.weight_on_bit_n
    return replace(
        friction,
        coulomb_n_m=friction.coulomb_n_m * scale,
        weakening_n_m=friction.weakening_n_m * scale,
        weight_on_bit_n=weight_on_bit_n,
    )


def floor_curve(
    friction: FrictionEstimate, impedance: float, fractions: tuple[float, ...] = CURVE_FRACTIONS
) -> list[list[float]]:
    """The stick-slip boundary on the operating map: [WOB [N], floor [rad/s]] at each of
    ``fractions`` of the WOB the friction was read at (below the floor, or above the WOB,
    the bit stick-slips)."""
    points = []
    for fraction in fractions:
        wob = friction.weight_on_bit_n * fraction
        points.append([wob, stick_slip_floor(at_weight_on_bit(friction, wob), impedance)])
    return points


NEAR_FLOOR_RAD_S = 4.0
SLOWEST_SHARE = 0.1


def approach_share(speed: float, floor: float) -> float:
    """The share of the operator's ramp rate a request comes down at near the floor: all
    of it ``NEAR_FLOOR_RAD_S`` or more above, down to ``SLOWEST_SHARE`` at the floor.  A
    bit brought down fast to a request near the floor undershoots it (on the paper's well
    a 0.5 rad/s^2 ramp from 10 to 3.5 rad/s took the bit to 2.6 rad/s and stuck it for
    3 s; at 0.2 rad/s^2 it did not stick), for there the bit's own damping is nearly nil."""
    return min(max((speed - floor) / NEAR_FLOOR_RAD_S, SLOWEST_SHARE), 1.0)
