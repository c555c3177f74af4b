"""Compiled closed loop for studies: the drillstring kernel with any registered law inside.

The law's own kernels (:mod:`controller.laws.base`) and the command limiter
(:func:`controller.safety.limit_command`) are compiled here as they are: the same code the
controller runs interpreted, so there is no twin to keep in step (a test steps the plant
with the interpreted law and compares sample by sample).  The study controller samples
the bit speed on the plant's grid, so z(t - tau) is the sample M steps back; z'(t - tau) is
taken as ``derivative`` says; it commands every ``control_every`` plant steps.
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import numpy as np

from controller.laws import KernelLaw
from controller.safety import limit_command
from hil.engines import sensing
from plant_emulator import kernel, top_drive
from plant_emulator.jit import njit, stamped_by

DERIVATIVE_MODES = {"centered": 0, "backward": 1, "exact": 2, "exact_late": 3}

_limit = njit(cache=True)(limit_command)


@njit(cache=True)
def centered_difference(before: float, after: float, spacing: float) -> float:
    """z'(t) from z(t - spacing) and z(t + spacing): time-aligned, second order.

    The law looks tau into the past, so the sample after t - tau is already known: the
    centred difference is causal here, and real in frequency (gain sin(wh)/(wh)), so the
    neutral coefficient d - b K0 of the closed loop stays between d and d - b K0.
    """
    return (after - before) / (2.0 * spacing)


@njit(cache=True)
def backward_difference(before: float, now: float, spacing: float) -> float:
    """(z(t) - z(t - spacing)) / spacing: the derivative half a sample earlier."""
    return (now - before) / spacing


@njit(cache=True)
def delayed_bit_speed(
    hist: np.ndarray, k_next: int, m: int, h: float, derivative: int
) -> tuple[float, float]:
    """z and z' at t_{k+1} - m h from the plant's history, z' as ``derivative`` says.

    0 centred difference about t - tau, 1 backward difference ending at t - tau, 2 the
    plant's exact z'(t - tau) (an oracle no rig has), 3 the exact derivative one sample
    late, z'(t - tau - h): the misalignment that breaks the neutral cancellation.
    """
    ring = hist.shape[1]
    lag = (k_next - m) % ring
    z = hist[kernel.H_Z, lag]
    before = hist[kernel.H_Z, (k_next - m - 1) % ring]
    if derivative == 0:
        zdot = centered_difference(before, hist[kernel.H_Z, (k_next - m + 1) % ring], h)
    elif derivative == 1:
        zdot = backward_difference(before, z, h)
    elif derivative == 2:
        zdot = hist[kernel.H_ZDOT, lag]
    else:
        zdot = hist[kernel.H_ZDOT, (k_next - m - 1) % ring]
    return z, zdot


@njit(cache=True)
def _sense(
    sp: np.ndarray, ss: np.ndarray, rings: np.ndarray, meta: np.ndarray, t: float, row: np.ndarray
) -> None:
    """The sensing path's step on one plant output row (its z and surface signals)."""
    sensing.sense_step(
        sp, ss, rings, meta, t, row[kernel.O_Z], row[kernel.O_SURF_SPEED], row[kernel.O_SURF_TORQUE]
    )


def _no_law(*args: Any) -> Any:
    raise RuntimeError("run_law_loop runs as compiled_loop(law) returns it, bound to a law")


law_update: Callable[..., float] = _no_law
law_engage: Callable[..., None] = _no_law


def run_law_loop(
    p: np.ndarray,
    hist: np.ndarray,
    scal: np.ndarray,
    law_p: np.ndarray,
    law_s: np.ndarray,
    limits: np.ndarray,
    derivative: int,
    lag_steps: int,
    control_every: int,
    initial: np.ndarray,
    disturbance: np.ndarray,
    out: np.ndarray,
    drive: np.ndarray,
    drive_state: np.ndarray,
    carry: np.ndarray,
    sp: np.ndarray,
    ss: np.ndarray,
    rings: np.ndarray,
    meta: np.ndarray,
) -> None:
    """Advance ``len(disturbance)`` steps with the law commanding the top drive.

    ``limits`` = (min_speed, max_speed, max_acceleration) of the command limiter, the
    fallback speed, and (min_speed, max_speed, max_acceleration) of the velocity source
    (the plant's ``[actuator]``; an acceleration of 0 follows the command at once);
    ``initial`` is the plant's current output row (the surface signals the law first
    reads, and the top-drive speed it starts from, bumplessly).  ``drive`` is the top
    drive with inertia (:mod:`plant_emulator.top_drive`), the command its speed
    reference; an inertia of 0 is the velocity source (6).  ``carry`` = (last command,
    engaged, fallen back, the velocity source's speed) continues a run chunk by chunk: 0
    engaged starts it (bumplessly, from the drive's speed), and the loop leaves its last
    command there.

    ``sp``, ``ss``, ``rings``, ``meta``: the sensing path (:mod:`hil.engines.sensing`).
    Its mode ``exact`` reads the plant's history (the paper's figures); the others read z
    as the controller's runtime would, and the law reads the surface sensors as they err.
    Until the first usable z the drive holds its speed; a gap later holds the last
    command, a loss (no sample as recent as t - tau, an implausible observer) falls back
    to the fallback speed until z is usable again (the runtime's policy).
    """
    h = p[kernel.P_H]
    dt = control_every * h
    command = carry[0] if carry[1] > 0.0 else initial[kernel.O_OMEGA]
    exact = int(sp[sensing.SP_MODE]) == sensing.EXACT
    if ss[sensing.SS_SEEDED] == 0.0:
        _sense(sp, ss, rings, meta, scal[kernel.S_K] * h, initial)
    row = np.empty(kernel.N_OUT)
    for i in range(disturbance.shape[0]):
        if int(scal[kernel.S_K]) % control_every == 0:
            k_next = int(scal[kernel.S_K]) + 1
            kind = sensing.INTERPOLATED
            if exact:
                z, zdot = delayed_bit_speed(hist, k_next, lag_steps, h, derivative)
            else:
                z, zdot, kind = sensing.delayed_value(sp, ss, rings, meta, scal[kernel.S_K] * h)
            speed, torque = ss[sensing.SS_SURFACE_SPEED], ss[sensing.SS_SURFACE_TORQUE]
            target = command
            if kind < sensing.GAP:
                if carry[1] == 0.0:
                    law_engage(law_p, law_s, command, z, zdot, speed, torque)
                    carry[1] = 1.0
                target = law_update(law_p, law_s, z, zdot, speed, torque, dt)
            elif kind == sensing.LOST and carry[1] != 0.0:
                carry[1] = 0.0  # feedback lost: the fallback speed, engaging again later
                carry[2] = 1.0
            if kind == sensing.LOST and carry[2] != 0.0:
                target = limits[3]
            command = _limit(target, command, dt, limits[0], limits[1], limits[2])
        omega = command
        if drive[top_drive.D_J] == 0.0 and limits[6] > 0.0:
            target = min(max(command, limits[4]), limits[5])
            omega = carry[3] + min(max(target - carry[3], -limits[6] * h), limits[6] * h)
            carry[3] = omega
        if drive[top_drive.D_J] > 0.0:
            omega = top_drive.drive_step(
                drive, drive_state, command, top_drive.upgoing_next(p, hist, scal), p
            )
        kernel.advance(p, hist, scal, omega, disturbance[i], row)
        _sense(sp, ss, rings, meta, scal[kernel.S_K] * h, row)
        for j in range(kernel.N_OUT):
            out[i, j] = row[j]
    carry[0] = command


_COMPILED: dict[type[KernelLaw], Callable[..., None]] = {}


def compiled_loop(law: type[KernelLaw]) -> Callable[..., None]:
    """The loop bound to the law's ``update`` and ``engage``, compiled once per law.

    Each law gets a copy of :func:`run_law_loop` whose globals name its kernels, so the
    compiled loop's arguments are arrays and numbers only and numba's disk cache keeps it
    (stamped by the law's module too, :mod:`plant_emulator.jit`)."""
    if law not in _COMPILED:
        scope = dict(run_law_loop.__globals__)
        scope.update(law_update=njit(law.update), law_engage=njit(law.engage))
        bound = types.FunctionType(run_law_loop.__code__, scope, f"run_law_loop_{law.__name__}")
        bound.__qualname__ = bound.__name__
        bound.__doc__ = run_law_loop.__doc__
        _COMPILED[law] = njit(cache=True, nogil=True)(stamped_by(bound, [law.__module__]))
    return _COMPILED[law]
