"""Compiled closed loop for sweeps: the drillstring kernel with the law (26) inside the loop.

This mirrors :mod:`controller.law` sample for sample (a test steps the plant with the
controller's own functions and compares) so that thousands of scenarios can run
without a Python call per step.  The controller samples the bit speed on the plant's
grid; z(t - tau) is the sample M steps back and z'(t - tau) is taken as ``derivative``
says.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant_emulator import kernel

DERIVATIVE_MODES = {"centered": 0, "backward": 1, "exact": 2, "exact_late": 3}


@njit(cache=True)
def run_delayed_feedback(
    p: np.ndarray,
    hist: np.ndarray,
    scal: np.ndarray,
    omega0: float,
    k0: float,
    k1: float,
    derivative: int,
    lag_steps: int,
    disturbance: np.ndarray,
    out: np.ndarray,
) -> None:
    """Advance ``len(disturbance)`` steps under the law (26).

    Omega(t) = Omega0 + K0 z'(t - tau) + K1 (z(t - tau) - Omega0).

    ``derivative``: 0 centred difference about t - tau, 1 backward difference ending at
    t - tau, 2 the plant's exact z'(t - tau) (an oracle no rig has), 3 the exact
    derivative one sample late, z'(t - tau - h): the misalignment that breaks the
    neutral cancellation d - b K0 ~ 0.  ``lag_steps`` is the controller's delay tau_c in
    plant steps (the plant's own tau is ``P_M`` steps; they differ in mismatch studies).
    """
    ring = hist.shape[1]
    m = lag_steps
    h = p[kernel.P_H]
    row = np.empty(kernel.N_OUT)
    for i in range(disturbance.shape[0]):
        k_next = int(scal[kernel.S_K]) + 1
        lag = (k_next - m) % ring
        z_lag = hist[kernel.H_Z, lag]
        if derivative == 0:
            zdot = (
                hist[kernel.H_Z, (k_next - m + 1) % ring]
                - hist[kernel.H_Z, (k_next - m - 1) % ring]
            ) / (2.0 * h)
        elif derivative == 1:
            zdot = (z_lag - hist[kernel.H_Z, (k_next - m - 1) % ring]) / h
        elif derivative == 2:
            zdot = hist[kernel.H_ZDOT, lag]
        else:
            zdot = hist[kernel.H_ZDOT, (k_next - m - 1) % ring]
        omega = omega0 + k0 * zdot + k1 * (z_lag - omega0)
        kernel.advance(p, hist, scal, omega, disturbance[i], row)
        for j in range(kernel.N_OUT):
            out[i, j] = row[j]
