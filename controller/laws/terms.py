"""The well's quantities that tuning rules are written in (for the surface-signal laws).

With v the string-top speed and S the surface torque, the travelling waves at the top of
the string (the D'Alembert variables of sec. 2) are

    phi'(t) = (v - S / zeta) / 2   (up-going),      psi'(t) = (v + S / zeta) / 2   (down-going),

zeta = sqrt(I G J) the string's characteristic impedance, and the top boundary condition
(2) with the velocity source (6) reflects them as psi' = -Upsilon phi' + c Omega,
c = c_a / (c_a + zeta).  A top drive commanding Omega = (Upsilon / c) phi' therefore
absorbs every up-going wave (no reflection), which is the idea behind Z-Torque; a torque
feedback Omega = -k S does the same for k = 1 / zeta - 1 / c_a (SoftTorque).
"""

from __future__ import annotations

from dataclasses import dataclass

from controller.laws.base import LawContext
from controller.well import first_torsional_mode


@dataclass(frozen=True)
class StringTerms:
    impedance: float  # zeta [N m s]
    top_damping: float  # c_a [N m s]
    upsilon: float  # reflection coefficient of the top, (c_a - zeta) / (c_a + zeta)
    transmission: float  # c = c_a / (c_a + zeta)
    first_mode: float  # first torsional natural frequency [rad/s], top held
    static_torque: float  # W_ob R_b mu_sb [N m]
    coulomb_torque: float  # W_ob R_b mu_cb [N m]

    @classmethod
    def of(cls, context: LawContext) -> StringTerms:
        c = context.well.constants()
        return cls(
            impedance=c.impedance,
            top_damping=context.well.top_damping_n_m_s,
            upsilon=c.upsilon,
            transmission=c.top_transmission,
            first_mode=first_torsional_mode(context.well),
            static_torque=c.static_torque,
            coulomb_torque=c.coulomb_torque,
        )
