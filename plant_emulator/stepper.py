"""Drillstring stepper: the bookkeeping around the compiled travelling-wave step.

``DrillstringStepper.step()`` owns time, validation and the history; the maths lives in
:func:`plant_emulator.kernel.advance`.  ``simulate_open_loop`` runs a whole prescribed
input in one compiled call, for sweeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_emulator import kernel
from plant_emulator.actuator import TopDrive, ramp_steps
from plant_emulator.friction import sliding_bit_torque
from plant_emulator.top_drive import DS_OMEGA, InertialTopDrive, drive_steps, upgoing_next
from rigkit.well import Well

DEFAULT_MAX_STEP_S = 1e-3
# the columns a trace of the drillstring has, in CSV and .npz order (PlantSample's names)
TRACE_COLUMNS = (
    "t",
    "bit_speed",
    "top_drive_speed",
    "torque_on_bit",
    "axial_y",
    "surface_speed",
    "surface_torque",
)


@dataclass(frozen=True)
class StepGrid:
    """Time grid h = 2 tau / N (N even), so both delays tau and 2 tau are whole steps."""

    step: float
    steps_per_round_trip: int

    @property
    def steps_per_delay(self) -> int:
        """Steps in one delay tau."""
        return self.steps_per_round_trip // 2

    @classmethod
    def for_delay(cls, tau: float, max_step: float = DEFAULT_MAX_STEP_S) -> StepGrid:
        if not (math.isfinite(max_step) and max_step > 0.0):
            raise ValueError(f"max_step must be a positive number, got {max_step!r}")
        half = max(2, math.ceil(tau / max_step))
        return cls(step=tau / half, steps_per_round_trip=2 * half)


@dataclass(frozen=True)
class PlantSample:
    """What the drillstring shows at one instant."""

    t: float
    bit_speed: float
    torque_on_bit: float
    axial_y: float
    surface_speed: float
    surface_torque: float
    top_drive_speed: float
    bit_acceleration: float
    stuck: bool


def pack_parameters(well: Well, grid: StepGrid) -> np.ndarray:
    """The kernel's parameter vector for ``well`` on ``grid``."""
    c = well.constants()
    p = np.zeros(kernel.N_PARAMS)
    p[kernel.P_PSI] = c.psi
    p[kernel.P_INV_IB] = 1.0 / well.bha_inertia_kg_m2
    p[kernel.P_CB] = well.bit_viscous_damping_n_m_s
    p[kernel.P_WR] = well.weight_on_bit_n * well.bit_radius_m
    p[kernel.P_MUS] = well.mu_static
    p[kernel.P_MUC] = well.mu_coulomb
    p[kernel.P_GV] = well.stribeck_decay / well.stribeck_velocity_rad_s
    p[kernel.P_UPS] = c.upsilon
    p[kernel.P_CTOP] = c.top_transmission
    p[kernel.P_Z] = c.impedance
    p[kernel.P_IB] = well.bha_inertia_kg_m2
    p[kernel.P_H] = grid.step
    p[kernel.P_N] = grid.steps_per_round_trip
    p[kernel.P_M] = grid.steps_per_delay
    p[kernel.P_M0] = well.axial_mass_kg
    p[kernel.P_C0] = well.axial_damping_kg_s
    p[kernel.P_K0] = well.axial_stiffness_kg_s2
    p[kernel.P_MU1] = well.bit_geometry_per_m
    p[kernel.P_ROP] = well.rate_of_penetration_m_s
    p[kernel.P_CA] = well.top_damping_n_m_s
    p[kernel.P_LUMPED] = 1.0 if well.lumped else 0.0
    p[kernel.P_K] = well.shear_modulus_pa * well.polar_moment_m4 / well.length_m
    p[kernel.P_INV_IEQ] = 1.0 / lumped_inertia(well)
    return p


def lumped_inertia(well: Well) -> float:
    """I_eq = I_B + I L / 3: the BHA and the Rayleigh share of a uniform string's inertia."""
    return well.bha_inertia_kg_m2 + well.inertia_per_length_kg_m * well.length_m / 3.0


def _require_finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


class DrillstringStepper:
    """The drillstring of (3)-(5) and (9), advanced one grid step at a time.

    At t = 0 the bit engages the rock with both ends rotating at ``omega0``.  The
    top-drive speed passed to :meth:`step` is the speed at the end of that step.
    """

    def __init__(self, well: Well, omega0: float, max_step: float = DEFAULT_MAX_STEP_S):
        self.well = well
        self.constants = well.constants()
        self.grid = StepGrid.for_delay(self.constants.tau, max_step)
        self.params = pack_parameters(well, self.grid)
        omega0 = _require_finite("omega0", omega0)
        self.history = np.zeros((kernel.N_HIST, self.grid.steps_per_round_trip + 2))
        self.scalars = np.zeros(kernel.N_SCALARS)
        kernel.init_history(self.params, self.history, self.scalars, omega0)
        self._row = np.zeros(kernel.N_OUT)
        self._row[kernel.O_Z] = omega0
        self._row[kernel.O_TOB] = self.history[kernel.H_TOB, 0]
        self._row[kernel.O_Y] = self.scalars[kernel.S_Y]
        self._row[kernel.O_SURF_SPEED] = omega0
        self._row[kernel.O_SURF_TORQUE] = 0.0
        self._row[kernel.O_OMEGA] = omega0
        self._row[kernel.O_ZDOT] = self.history[kernel.H_ZDOT, 0]
        self._row[kernel.O_STUCK] = self.scalars[kernel.S_STUCK]

    def set_history(
        self, bit_speed: np.ndarray, bit_acceleration: np.ndarray, top_drive_speed: np.ndarray
    ) -> None:
        """Start from a given initial history on t = -(N+1) h ... 0 (N + 2 samples each).

        The bit must slide forward over the whole history (z > 0).  The downgoing wave is
        reconstructed from the bit equation, b = (z' + Psi z + T(z)/I_B) / (2 Psi), so the
        run from t = 0 on satisfies (3) with exactly this z and z' as its past.
        """
        if self.well.lumped:
            raise ValueError("set_history: a history of the travelling waves; the string is lumped")
        ring = self.history.shape[1]
        arrays = [
            np.asarray(a, dtype=float) for a in (bit_speed, bit_acceleration, top_drive_speed)
        ]
        for name, a in zip(
            ("bit_speed", "bit_acceleration", "top_drive_speed"), arrays, strict=True
        ):
            if a.shape != (ring,):
                raise ValueError(f"{name}: expected {ring} samples, got shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: must be finite")
        z, zdot, omega = arrays
        if np.any(z <= 0.0):
            raise ValueError("bit_speed: the initial history must keep the bit sliding (z > 0)")
        c = self.constants
        torque = np.asarray(sliding_bit_torque(self.well, z))
        b = (zdot + c.psi * z + torque / self.well.bha_inertia_kg_m2) / (2.0 * c.psi)
        slots = np.arange(-(ring - 1), 1) % ring
        self.history[kernel.H_Z, slots] = z
        self.history[kernel.H_ZDOT, slots] = zdot
        self.history[kernel.H_B, slots] = b
        self.history[kernel.H_E, slots] = 0.0
        self.history[kernel.H_OMEGA, slots] = omega
        self.history[kernel.H_TOB, slots] = torque
        self.scalars[kernel.S_K] = 0.0
        self.scalars[kernel.S_SLOT] = 0.0
        self.scalars[kernel.S_STUCK] = 0.0
        self._row[kernel.O_Z] = z[-1]
        self._row[kernel.O_TOB] = torque[-1]
        self._row[kernel.O_OMEGA] = omega[-1]
        self._row[kernel.O_ZDOT] = zdot[-1]
        self._row[kernel.O_STUCK] = 0.0

    @property
    def history_times(self) -> np.ndarray:
        """The N + 2 instants ``set_history`` takes samples at, oldest first."""
        ring = self.history.shape[1]
        return np.arange(-(ring - 1), 1) * self.grid.step

    @property
    def step_index(self) -> int:
        return int(self.scalars[kernel.S_K])

    @property
    def t(self) -> float:
        return self.step_index * self.grid.step

    def current_row(self) -> np.ndarray:
        """The current outputs as a kernel row (see ``kernel.O_*``)."""
        return self._row.copy()

    def upgoing_next(self) -> float:
        """The up-going wave phi' at the top at the end of the next step (already known)."""
        return float(upgoing_next(self.params, self.history, self.scalars))

    def sample(self) -> PlantSample:
        """The current outputs, without advancing."""
        return sample_from_row(self.t, self._row)

    def step(self, top_drive_speed: float, disturbance: float = 0.0) -> PlantSample:
        """Advance one step; NaN or infinite inputs are refused with ``ValueError``."""
        omega = _require_finite("top_drive_speed", top_drive_speed)
        dist = _require_finite("disturbance", disturbance)
        kernel.advance(self.params, self.history, self.scalars, omega, dist, self._row)
        return self.sample()

    def run(self, top_drive_speed: np.ndarray, disturbance: np.ndarray | None = None) -> np.ndarray:
        """Advance ``len(top_drive_speed)`` steps in one compiled call; rows are kernel outputs."""
        omega = np.ascontiguousarray(top_drive_speed, dtype=float)
        dist = (
            np.zeros_like(omega)
            if disturbance is None
            else np.ascontiguousarray(disturbance, dtype=float)
        )
        out = np.empty((omega.shape[0], kernel.N_OUT))
        self.run_into(omega, dist, out)
        return out

    def run_into(self, omega: np.ndarray, disturbance: np.ndarray, out: np.ndarray) -> None:
        """:meth:`run` into a given C-contiguous (steps, N_OUT) float array (no allocation)."""
        if disturbance.shape != omega.shape or out.shape != (omega.shape[0], kernel.N_OUT):
            raise ValueError("disturbance, top_drive_speed and out must have the same length")
        if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(disturbance))):
            raise ValueError("top_drive_speed and disturbance must be finite")
        kernel.run_open_loop(self.params, self.history, self.scalars, omega, disturbance, out)
        if out.shape[0]:
            self.note_row(out[-1])

    def drive_block(self, drive: TopDrive, disturbance: np.ndarray, rows: np.ndarray) -> None:
        """``len(disturbance)`` steps behind ``drive``, its target held: the same run as that
        many ``drive.advance`` and :meth:`step` calls, in one compiled call."""
        if isinstance(drive, InertialTopDrive):
            drive_steps(
                self.params,
                self.history,
                self.scalars,
                drive.drive,
                drive.drive_state,
                drive.target,
                disturbance,
                rows,
            )
            if rows.shape[0]:
                self.note_row(rows[-1])
            drive.speed = float(drive.drive_state[DS_OMEGA])
            return
        omega = np.empty(disturbance.shape[0])
        step = drive.settings.max_acceleration * self.grid.step
        drive.speed = ramp_steps(drive.speed, drive.target, step, omega)
        self.run_into(omega, disturbance, rows)

    def change_bit(self, well: Well) -> None:
        """The bit in another rock from the next step on: the friction (4)-(5) and the
        weight on bit of ``well`` (a formation change; the string is the same)."""
        fresh = pack_parameters(well, self.grid)
        for slot in (kernel.P_CB, kernel.P_WR, kernel.P_MUS, kernel.P_MUC, kernel.P_GV):
            self.params[slot] = fresh[slot]
        self.well = well

    def set_weight_on_bit(self, weight_on_bit_n: float, rate_of_penetration_m_s: float) -> None:
        """The drawworks' WOB and the ROP it gives, from the next step on: W_ob R_b of
        (4)-(5) and the forcing c_0 ROP of (9)."""
        self.params[kernel.P_WR] = weight_on_bit_n * self.well.bit_radius_m
        self.params[kernel.P_ROP] = rate_of_penetration_m_s

    def note_row(self, row: np.ndarray) -> None:
        """The outputs of the last step, advanced by a loop outside :meth:`run`."""
        self._row[:] = row


def load_kernels(well: Well, omega0: float, max_step: float = DEFAULT_MAX_STEP_S) -> None:
    """Load the compiled kernels (numba's cache: most of a second) with one throwaway step
    of this well, so that a realtime run can take its t = 0 after the load, not before."""
    DrillstringStepper(well, omega0, max_step).step(omega0)


def sample_from_row(t: float, row: np.ndarray) -> PlantSample:
    return PlantSample(
        t=t,
        bit_speed=float(row[kernel.O_Z]),
        torque_on_bit=float(row[kernel.O_TOB]),
        axial_y=float(row[kernel.O_Y]),
        surface_speed=float(row[kernel.O_SURF_SPEED]),
        surface_torque=float(row[kernel.O_SURF_TORQUE]),
        top_drive_speed=float(row[kernel.O_OMEGA]),
        bit_acceleration=float(row[kernel.O_ZDOT]),
        stuck=bool(row[kernel.O_STUCK] > 0.5),
    )
