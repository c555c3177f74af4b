"""Reference solver of the distributed torsional model (1)-(2), independent of the neutral form.

The string is discretised as a chain of ``segments`` torsional springs GJ / dxi between
lumped inertias I dxi (half at each end, plus I_B at the bit), the classical finite
difference of the wave equation (1) on a staggered grid.  Time stepping is symplectic
Euler, stable for dt <= dxi sqrt(I / GJ) (Courant number <= 1).  The boundary conditions
(2) are applied at the end nodes:

* top, xi = 0: torque c_a (Omega(t) - theta_t(0, t)), taken implicitly in theta_t
  because c_a is stiff against the small end inertia;
* bit, xi = L: -T(theta_t(L, t)) with the stick phase resolved at each step (the bit
  stays at rest while the spring torque is within static friction).

It is slow (numpy over the nodes at every step) and deliberately plain: it exists to
cross-check :mod:`plant_emulator.kernel`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from plant_emulator.friction import sliding_friction_coefficient
from rigkit.well import Well


@dataclass(frozen=True)
class ReferenceTrace:
    t: np.ndarray
    bit_speed: np.ndarray
    torque_on_bit: np.ndarray
    surface_speed: np.ndarray


def simulate_distributed(
    well: Well,
    omega0: float,
    duration: float,
    top_drive_speed: Callable[[float], float] | None = None,
    segments: int = 1000,
    courant: float = 0.5,
) -> ReferenceTrace:
    """Integrate (1)-(2) from the rigid rotation at ``omega0`` (the bit engages at t = 0)."""
    if not 0.0 < courant <= 1.0:
        raise ValueError(f"courant must lie in (0, 1], got {courant}")
    gj = well.shear_modulus_pa * well.polar_moment_m4
    dxi = well.length_m / segments
    dt = courant * dxi * math.sqrt(well.inertia_per_length_kg_m / gj)
    n_steps = math.ceil(duration / dt)
    spring = gj / dxi
    mass = np.full(segments + 1, well.inertia_per_length_kg_m * dxi)
    mass[0] *= 0.5
    mass[-1] = 0.5 * mass[-1] + well.bha_inertia_kg_m2
    c_a = well.top_damping_n_m_s
    static = well.weight_on_bit_n * well.bit_radius_m * well.mu_static
    omega_of_t = top_drive_speed if top_drive_speed is not None else (lambda _t: omega0)

    theta = np.zeros(segments + 1)
    speed = np.full(segments + 1, float(omega0))
    stuck = omega0 == 0.0
    t_out = np.empty(n_steps + 1)
    z_out = np.empty(n_steps + 1)
    tob_out = np.empty(n_steps + 1)
    top_out = np.empty(n_steps + 1)
    t_out[0], z_out[0], top_out[0] = 0.0, omega0, omega0
    tob_out[0] = _sliding_torque(well, omega0)

    torque = np.empty(segments + 1)
    for step in range(1, n_steps + 1):
        t = step * dt
        twist = spring * np.diff(theta)
        torque[:-1] = twist
        torque[-1] = 0.0
        torque[1:] -= twist
        new_speed = speed + dt * torque / mass
        omega = omega_of_t(t)
        new_speed[0] = (mass[0] * speed[0] + dt * (torque[0] + c_a * omega)) / (mass[0] + dt * c_a)

        drive = torque[-1]
        z = speed[-1]
        if stuck and abs(drive) <= static:
            z_new, tob = 0.0, drive
        else:
            direction = math.copysign(1.0, z if z != 0.0 else drive)
            tob = _sliding_torque(well, z, direction)
            z_new = z + dt * (drive - tob) / mass[-1]
            stuck = False
            if z_new * direction <= 0.0 and abs(drive) <= static:
                z_new, tob, stuck = 0.0, drive, True
        new_speed[-1] = z_new
        speed = new_speed
        theta = theta + dt * speed
        t_out[step] = t
        z_out[step] = z_new
        tob_out[step] = tob
        top_out[step] = speed[0]
    return ReferenceTrace(t=t_out, bit_speed=z_out, torque_on_bit=tob_out, surface_speed=top_out)


def _sliding_torque(well: Well, z: float, direction: float | None = None) -> float:
    sign = math.copysign(1.0, z) if direction is None else direction
    if direction is None and z == 0.0:
        sign = 0.0
    mu = float(sliding_friction_coefficient(well, z))
    return well.bit_viscous_damping_n_m_s * z + well.weight_on_bit_n * well.bit_radius_m * mu * sign
