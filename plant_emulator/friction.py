"""Bit-rock interaction: the Stribeck torque on bit (4)-(5) and the open-loop operating point.

    T(z) = c_b z + W_ob R_b mu_b(z) sign(z),
    mu_b(z) = mu_cb + (mu_sb - mu_cb) exp(-gamma_b |z| / v_f).

At z = 0 the dry term is set-valued: the bit sticks while the torque the string applies
stays inside [-W_ob R_b mu_sb, W_ob R_b mu_sb].  The steppers handle that phase exactly;
the functions here give the torque of a sliding bit.
"""

from __future__ import annotations

from rigkit.well import Well, sliding_bit_torque, sliding_friction_coefficient

__all__ = ["sliding_bit_torque", "sliding_friction_coefficient", "steady_bit_speed"]


def steady_bit_speed(well: Well, omega0: float) -> float:
    """Open-loop equilibrium z* solving T(z*) = c_a (Omega0 - z*), or 0 if the bit sticks.

    At equilibrium the travelling waves are constant and the string transmits
    c_a (Omega0 - z) to the bit (from (3) with z, Omega constant).  The residual
    T(z) - c_a (Omega0 - z) is convex on (0, Omega0], negative at 0+ when c_a Omega0
    exceeds static friction and positive at Omega0, so the root is unique.
    """
    c_a = well.top_damping_n_m_s
    if omega0 <= 0.0:
        return 0.0
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    if c_a * omega0 <= static:
        return 0.0

    def residual(z: float) -> float:
        return float(sliding_bit_torque(well, z)) - c_a * (omega0 - z)

    from scipy.optimize import brentq  # scipy costs a quarter second to import

    return float(brentq(residual, 1e-12, omega0, xtol=1e-12, rtol=1e-12))
