"""Synthetic drilling logs from a known well, with the defects real logs carry.

The emulator's drillstring (3)-(5) and (9) turns open loop at ``omega0`` while its WOB
swings (the friction (4)-(5) scaled by it) and the motor stalls; the log is sampled at
``rate_hz`` and then spoiled as real exports are: glitches (dips of -100 to -260 rpm) on a
share of one channel's samples, the surface channels low-passed before export, sensor
noise.  A calibration that recovers the well from such a log can be checked against the
truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from hil.calibration.channels import CHANNELS, UNITS
from hil.calibration.replay import run_well
from rigkit.well import Well

RPM = UNITS["rpm"][1]  # rad/s in one rpm
DRIVE_STEP_S = 1e-4


@dataclass(frozen=True)
class Defects:
    """What spoils the log (all off: a clean log of the emulator)."""

    glitch_fraction: float = 0.15
    glitch_channel: str = "bit_speed"
    export_lowpass_hz: float = 15.0  # surface channels, causal second order; 0: none
    wob_swing: float = 0.2  # +- share of the well's WOB
    wob_period_s: float = 15.0
    stall_starts_s: tuple[float, ...] = (22.0, 41.0)
    stall_s: float = 1.5
    noise: float = 0.01  # of each channel's standard deviation

    @classmethod
    def none(cls) -> Defects:
        return cls(0.0, "bit_speed", 0.0, 0.0, 15.0, (), 1.5, 0.0)


def lab_rig_well() -> Well:
    """A lab rig as one lumped mode: a small motor, a 1 m steel shaft of 2 mm, a rotor of
    4e-4 kg m^2 braked by a pad (10 N on a 10 mm radius): stick-slip of about 0.37 s at
    6 rad/s."""
    from rigkit.well import default_well

    shaft = math.pi * 0.002**4 / 32.0
    return default_well().with_changes(
        string_model="lumped",
        length_m=1.0,
        inertia_per_length_kg_m=7850.0 * shaft,
        polar_moment_m4=shaft,
        shear_modulus_pa=79.3e9,
        top_damping_n_m_s=10.0,
        bha_inertia_kg_m2=4e-4,
        bit_radius_m=0.01,
        weight_on_bit_n=10.0,
        bit_viscous_damping_n_m_s=1e-4,
        mu_static=0.5,
        mu_coulomb=0.3,
        axial_mass_kg=1.0,
        axial_damping_kg_s=10.0,
        axial_stiffness_kg_s2=1000.0,
        bit_geometry_per_m=0.0,
        rate_of_penetration_m_s=0.0,
    )


def drive(t: np.ndarray, omega0: float, defects: Defects) -> np.ndarray:
    """The motor speed: ``omega0``, and zero while it stalls."""
    omega = np.full(t.shape, omega0)
    for start in defects.stall_starts_s:
        omega[(t >= start) & (t < start + defects.stall_s)] = 0.0
    return omega


def weight_on_bit(t: np.ndarray, well: Well, defects: Defects) -> np.ndarray:
    phase = 2.0 * math.pi * t / defects.wob_period_s
    return well.weight_on_bit_n * (1.0 + defects.wob_swing * np.sin(phase))


def true_signals(
    well: Well, omega0: float, duration_s: float, defects: Defects
) -> dict[str, np.ndarray]:
    """The emulator's signals on its own grid, the WOB changed every 10 ms."""
    times = np.arange(0.0, duration_s + DRIVE_STEP_S, DRIVE_STEP_S)
    omega = drive(times, omega0, defects)
    return run_well(well, duration_s, omega, weight_on_bit(times, well, defects), times)


def _glitches(n: int, fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices in bursts of 1-8 covering ``fraction`` of ``n``, and their dips."""
    hit = np.zeros(n, dtype=bool)
    while hit.mean() < fraction:
        start = int(rng.integers(0, n))
        hit[start : start + int(rng.integers(1, 9))] = True
    dips = -rng.uniform(100.0, 260.0, n) * RPM
    return hit, dips


def reference_signals(
    well: Well, omega0: float, duration_s: float, defects: Defects, segments: int = 1000
) -> dict[str, np.ndarray]:
    """The reference solver's signals (:mod:`plant_emulator.reference`: the wave equation
    (1)-(2) as a chain of ``segments``, no delay equation anywhere), the motor stalling as
    ``defects`` say; its WOB is the well's (the solver's friction takes no signal)."""
    from plant_emulator.reference import simulate_distributed

    trace = simulate_distributed(
        well,
        omega0,
        duration_s,
        top_drive_speed=lambda t: float(drive(np.array([t]), omega0, defects)[0]),
        segments=segments,
    )
    motor = drive(trace.t, omega0, defects)
    return {
        "time": trace.t,
        "bit_speed": trace.bit_speed,
        "surface_speed": trace.surface_speed,
        "surface_torque": well.top_damping_n_m_s * (motor - trace.surface_speed),
        "torque_on_bit": trace.torque_on_bit,
        "wob": np.full(trace.t.size, well.weight_on_bit_n),
    }


def synthetic_log(
    well: Well,
    omega0: float,
    duration_s: float = 60.0,
    rate_hz: float = 1000.0,
    defects: Defects | None = None,
    seed: int = 0,
    skip_s: float = 10.0,
    solver: str = "emulator",
) -> dict[str, np.ndarray]:
    """A log of ``duration_s`` at ``rate_hz`` (channels in SI, ``time`` among them), begun
    ``skip_s`` after the bit engaged (a log starts in mid-drilling; stall times count from
    the log's start), made by the emulator (``solver = "emulator"``) or by the reference
    solver of the wave equation (``"reference"``: the WOB constant)."""
    from scipy.signal import butter, lfilter

    defects = Defects() if defects is None else defects
    rng = np.random.default_rng(seed)
    shifted = replace(defects, stall_starts_s=tuple(s + skip_s for s in defects.stall_starts_s))
    make = {"emulator": true_signals, "reference": reference_signals}[solver]
    truth = make(well, omega0, duration_s + skip_s, shifted)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    log = {"time": t}
    for channel in CHANNELS[1:]:
        log[channel] = np.interp(t + skip_s, truth["time"], truth[channel])
    if defects.export_lowpass_hz > 0.0:
        b, a = butter(2, defects.export_lowpass_hz, fs=rate_hz)
        for channel in ("surface_speed", "surface_torque"):
            start = log[channel][0]
            log[channel] = start + lfilter(b, a, log[channel] - start)
    if defects.noise > 0.0:
        for channel in CHANNELS[1:]:
            log[channel] = log[channel] + rng.normal(
                0.0, defects.noise * np.std(log[channel]), t.size
            )
    if defects.glitch_fraction > 0.0:
        hit, dips = _glitches(t.size, defects.glitch_fraction, rng)
        log[defects.glitch_channel] = np.where(
            hit, log[defects.glitch_channel] + dips, log[defects.glitch_channel]
        )
    return log
