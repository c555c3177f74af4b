"""A top drive with inertia and its own speed loop: the plant option ``[top_drive]``.

The paper's top drive is a velocity source (6): Omega is whatever is commanded.  A real
top drive is a motor of inertia J (2900 kg m^2 in the NORCE open drilling simulator) that
a speed loop drives towards the commanded speed, within a torque limit, and that drives the
string through the coupling c_a of the top boundary condition (2):

    J Omega' = T_m - S,     S = c_a (Omega - v),
    T_m = sat(K_p (Omega_ref - Omega) + K_i int (Omega_ref - Omega)),  |T_m| <= torque_limit,

v the string-top speed.  With phi' the up-going wave at the top (known one step ahead
from the plant's history) v = (1 - Upsilon) phi' + c Omega, so the surface torque is
linear in Omega and each step is integrated implicitly (backward Euler in Omega; the PI
explicit, with anti-windup while the torque saturates).  K_p = J ``bandwidth_rad_s``,
K_i = K_p ``integral_corner_rad_s``.  ``inertia_kg_m2 = 0`` (the default) keeps the
velocity source.

A motor driven without a speed loop (a lab rig's DC motor at a set voltage) follows its
torque-speed line instead: ``torque_line_n_m_s`` = s > 0 gives T_m = s (Omega_ref - Omega)
within the torque limit, the command being the motor's no-load speed (K_p = s, K_i = 0;
at stall T_m = s Omega_ref, or the limit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant_emulator import kernel
from plant_emulator.actuator import ActuatorSettings, TopDrive
from plant_emulator.jit import njit
from rigkit.settings import Settings, require, setting

D_J, D_KP, D_KI, D_TMAX = range(4)
N_DRIVE = 4
DS_OMEGA, DS_INT = 0, 1
N_DRIVE_STATE = 2


@dataclass(frozen=True)
class TopDriveSettings(Settings):
    SECTION = "top_drive"

    inertia_kg_m2: float = setting(
        0.0, unit="kg m^2", ge=0.0, le=1e5, help="the motor's inertia; 0: the velocity source (6)"
    )
    torque_limit_n_m: float = setting(
        80_000.0, unit="N m", gt=0.0, le=1e7, help="the motor's torque limit"
    )
    bandwidth_rad_s: float = setting(
        10.0, unit="rad/s", gt=0.0, le=200.0, help="the drive's own speed loop"
    )
    integral_corner_rad_s: float = setting(
        2.0, unit="rad/s", ge=0.0, le=200.0, help="its PI corner (at most the bandwidth)"
    )
    torque_line_n_m_s: float = setting(
        0.0,
        unit="N m s",
        ge=0.0,
        le=1e7,
        help="a motor on its torque-speed line instead of the speed loop: the line's slope "
        "(the command its no-load speed); 0: the speed loop",
    )

    def validate(self) -> None:
        require(
            self.torque_line_n_m_s == 0.0 or self.inertial,
            "top_drive.torque_line_n_m_s: a motor's line needs its inertia "
            "(top_drive.inertia_kg_m2 > 0)",
        )
        require(
            self.integral_corner_rad_s <= self.bandwidth_rad_s,
            "top_drive.integral_corner_rad_s: must lie in [0, bandwidth_rad_s = "
            f"{self.bandwidth_rad_s:g}], got {self.integral_corner_rad_s!r}",
        )

    @property
    def inertial(self) -> bool:
        return self.inertia_kg_m2 > 0.0

    def params(self) -> np.ndarray:
        if self.torque_line_n_m_s > 0.0:
            return np.array(
                [self.inertia_kg_m2, self.torque_line_n_m_s, 0.0, self.torque_limit_n_m]
            )
        kp = self.inertia_kg_m2 * self.bandwidth_rad_s
        return np.array(
            [self.inertia_kg_m2, kp, kp * self.integral_corner_rad_s, self.torque_limit_n_m]
        )


@njit(cache=True)
def upgoing_next(p: np.ndarray, hist: np.ndarray, scal: np.ndarray) -> float:
    """phi' at the top at t_{k+1}: the wave that left the bit tau earlier (already known);
    for a lumped string, the spring's torque k theta (the surface torque, whatever Omega)."""
    if p[kernel.P_LUMPED] > 0.5:
        return p[kernel.P_K] * scal[kernel.S_THETA]
    back = (int(scal[kernel.S_K]) + 1 - int(p[kernel.P_M])) % hist.shape[1]
    return hist[kernel.H_Z, back] - hist[kernel.H_B, back]


@njit(cache=True)
def drive_step(
    d: np.ndarray, ds: np.ndarray, reference: float, upgoing: float, p: np.ndarray
) -> float:
    """The top-drive speed at t_{k+1} under the speed loop, given phi'(t_{k+1})."""
    h = p[kernel.P_H]
    c_a = p[kernel.P_CA]
    omega = ds[DS_OMEGA]
    error = reference - omega
    demand = d[D_KP] * error + ds[DS_INT]
    torque = min(max(demand, -d[D_TMAX]), d[D_TMAX])
    if torque == demand:
        ds[DS_INT] += d[D_KI] * error * h
    k = h / d[D_J]
    if p[kernel.P_LUMPED] > 0.5:  # the string's torque k theta does not move with Omega
        omega = omega + k * (torque - upgoing)
    else:
        drive = torque + c_a * (1.0 - p[kernel.P_UPS]) * upgoing
        omega = (omega + k * drive) / (1.0 + k * c_a * (1.0 - p[kernel.P_CTOP]))
    ds[DS_OMEGA] = omega
    return omega


@njit(cache=True)
def drive_steps(
    p: np.ndarray,
    hist: np.ndarray,
    scal: np.ndarray,
    d: np.ndarray,
    ds: np.ndarray,
    reference: float,
    disturbance: np.ndarray,
    out: np.ndarray,
) -> None:
    """``len(disturbance)`` steps of the string under the drive's speed loop, its reference
    held (each step as :func:`drive_step` then :func:`kernel.advance`)."""
    row = np.empty(kernel.N_OUT)
    for i in range(disturbance.shape[0]):
        omega = drive_step(d, ds, reference, upgoing_next(p, hist, scal), p)
        kernel.advance(p, hist, scal, omega, disturbance[i], row)
        for j in range(kernel.N_OUT):
            out[i, j] = row[j]


def initial_state(omega0: float) -> np.ndarray:
    """Turning steadily at ``omega0`` off bottom: no torque, so the integrator is 0."""
    state = np.zeros(N_DRIVE_STATE)
    state[DS_OMEGA] = omega0
    return state


class InertialTopDrive(TopDrive):
    """The emulator's top drive with inertia: commands are the speed loop's reference."""

    def __init__(
        self,
        settings: TopDriveSettings,
        actuator: ActuatorSettings,
        kernel_params: np.ndarray,
        initial_speed: float,
    ):
        super().__init__(actuator, initial_speed)
        self.drive = settings.params()
        self.drive_state = initial_state(self.speed)
        self.kernel_params = kernel_params

    def advance(self, dt: float, upgoing: float = 0.0) -> float:
        self.speed = drive_step(
            self.drive, self.drive_state, self.target, upgoing, self.kernel_params
        )
        return self.speed


def make_top_drive(
    settings: TopDriveSettings,
    actuator: ActuatorSettings,
    kernel_params: np.ndarray,
    initial_speed: float,
) -> TopDrive:
    """The velocity source of (6), or the drive with inertia when ``settings`` has one."""
    if settings.inertial:
        return InertialTopDrive(settings, actuator, kernel_params, initial_speed)
    return TopDrive(actuator, initial_speed)
