"""The bit's friction curve as the controller has measured it: the floor's friction.

Any law with feedback gives the controller, every period, the bit speed and its derivative
at t - tau and the top's surface speed v and torque; the up-going wave at the top,
phi'(t) = (v - T_s / zeta) / 2, left the bit at t - tau, so the bit's torque balance of
sec. 2 gives the friction it met then, whatever the top did:

    T(z) = zeta (z - 2 phi'(t)) - I_B z'(t - tau).

Each sample, less the viscous c_b z and divided by the weight on bit the rig reads W (the
drawworks' hook load: friction (4)-(5) is W R_b mu), goes into a bin of bit speed (0.25
rad/s wide) that keeps an exponential mean over ``memory_s``: the friction per unit WOB at
each speed the bit has slid at, which a change of WOB does not blur.  The curve
y(z) = c_0 + c_1 exp(-d z) is fitted to the bins at their samples' mean speed (least
squares on c_0, c_1 for each Stribeck decay d of a grid, the best d kept; a bin weighs
the square root of its time, at most ``MAX_BIN_WEIGHT``, so the speed the bit holds for
long does not drown the others).

The told well's shape, its level fitted to the bins (the whole friction scales with the
rock and the WOB), is the curve until the bins contradict it: bins over 2 rad/s or more of
speed, the told shape missing them by more than ``SIGNIFICANT_MISFIT`` of the level (RMS),
and the free fit (c_0, c_1 >= 0) removing at least ``EXPLAINED_SHARE`` of that misfit, in
``PERSISTENCE`` fits in a row (the lag of z' at the start of a change of speed misreads
the torque for a moment: I_B z' is 2 % of the paper's friction at 0.5 rad/s^2).
A rig that has drilled at one speed only has not shown its Stribeck slope, and the floor
says so by being the told well's shape at the measured level; the slope shows only where
exp(-d z) still varies, so a friction whose weakening is spent below every speed visited
(a fast decay) is not identified either (docs/wob.md has the figures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.floor import FrictionEstimate

BIN_WIDTH_RAD_S = 0.25
MIN_SPEED_RAD_S = 0.5  # a sliding bit
MAX_ACCELERATION = 5.0  # rad/s^2: beyond, the waves' misalignment dominates
MIN_SPAN_RAD_S = 2.0  # the bins the fit needs: over this much speed
MIN_BINS = 5
MIN_BIN_WEIGHT = 0.1  # s of samples in a bin for it to count
MAX_BIN_WEIGHT = 2.0  # s: a bin the bit has held for long weighs no more than this
EXPLAINED_SHARE = 0.5
SIGNIFICANT_MISFIT = 2e-3  # RMS share of the level: the told shape is contradicted beyond
DECAYS = np.geomspace(0.05, 5.0, 60)  # s/rad: the grid of d = gamma_b / v_f
FIT_EVERY_S = 1.0
PERSISTENCE = 5  # fits in a row (s of samples) before the free fit replaces the told shape


@dataclass(frozen=True)
class CurveFit:
    coulomb: float  # c_0 per N of WOB [N m / N]
    weakening: float  # c_1 per N of WOB
    decay: float  # d [s/rad]
    identified: bool  # the bins showed the weakening (else the told shape)


class FrictionMap:
    """Bins of the friction per unit WOB against bit speed; the curve fitted to them."""

    def __init__(
        self,
        told: FrictionEstimate,
        impedance: float,
        inertia: float,
        max_speed: float,
        memory_s: float = 300.0,
    ):
        self.told = told
        self.impedance = impedance
        self.inertia = inertia
        self.memory_s = memory_s
        n = max(MIN_BINS, math.ceil(max_speed / BIN_WIDTH_RAD_S))
        # seconds of samples, decayed: stored grown by ``_grow`` = exp(t / memory_s), so a
        # sample touches one bin, not every bin
        self._grown = np.zeros(n)
        self._grow = 1.0
        self.mean = np.zeros(n)  # friction per unit WOB, less the viscous part
        self.mean_speed = np.zeros(n)  # where in the bin the samples were
        self.samples = 0
        w = told.weight_on_bit_n
        self._told = CurveFit(
            told.coulomb_n_m / w, told.weakening_n_m / w, told.decay_s_per_rad, False
        )  # the told well's curve per unit WOB
        self._fit = self._told
        self._since_fit = 0.0
        self._contradicted = 0  # fits in a row that contradicted the told shape

    def add(
        self,
        z: float,
        zdot: float,
        surface_speed: float,
        surface_torque: float,
        wob: float,
        dt: float,
    ) -> None:
        """One period's sample (skipped unless the bit slides steadily enough)."""
        if not (z >= MIN_SPEED_RAD_S and abs(zdot) <= MAX_ACCELERATION and wob > 0.0):
            return
        if not all(math.isfinite(v) for v in (zdot, surface_speed, surface_torque, dt)):
            return
        k = int(z / BIN_WIDTH_RAD_S)
        if k >= self.mean.size:
            return
        upgoing = 0.5 * (surface_speed - surface_torque / self.impedance)
        torque = self.impedance * (z - 2.0 * upgoing) - self.inertia * zdot
        y = (torque - self.told.viscous_n_m_s * z) / wob
        self._grow *= math.exp(dt / self.memory_s)
        if self._grow > 1e100:  # back to plain seconds now and then
            self._grown /= self._grow
            self._grow = 1.0
        self._grown[k] += dt * self._grow
        share = dt * self._grow / self._grown[k]
        self.mean[k] += (y - self.mean[k]) * share
        self.mean_speed[k] += (z - self.mean_speed[k]) * share
        self.samples += 1
        self._since_fit += dt
        if self._since_fit >= FIT_EVERY_S:
            self._since_fit = 0.0
            fit = self._fitted()
            self._contradicted = self._contradicted + 1 if fit.identified else 0
            if not fit.identified or self._contradicted >= PERSISTENCE or self._fit.identified:
                self._fit = fit

    @property
    def weight(self) -> np.ndarray:
        """Each bin's seconds of samples, decayed over ``memory_s``."""
        return self._grown / self._grow

    def curve(self) -> CurveFit:
        """The curve fitted last (every ``FIT_EVERY_S`` of samples)."""
        return self._fit

    def estimate(self, wob: float) -> FrictionEstimate:
        """The friction at the weight on bit ``wob``, as :mod:`controller.floor` reads it."""
        fit = self.curve()
        return FrictionEstimate(
            fit.coulomb * wob, fit.weakening * wob, fit.decay, self.told.viscous_n_m_s, wob
        )

    def _fitted(self) -> CurveFit:
        weight = self.weight
        used = weight >= MIN_BIN_WEIGHT
        if not used.any():
            return self._told
        z, y = self.mean_speed[used], self.mean[used]
        ww = np.minimum(weight[used], MAX_BIN_WEIGHT)  # the squares of the bins' weights
        told = self._told
        shape = told.coulomb + told.weakening * np.exp(-told.decay * z)
        level = float(np.sum(ww * y * shape) / np.sum(ww * shape * shape))
        scaled = CurveFit(told.coulomb * level, told.weakening * level, told.decay, False)
        told_residual = float(np.sum(ww * (y - level * shape) ** 2))
        misfit = math.sqrt(told_residual / float(np.sum(ww))) / float(np.mean(y))
        if used.sum() < MIN_BINS or np.ptp(z) < MIN_SPAN_RAD_S or misfit < SIGNIFICANT_MISFIT:
            return scaled
        # weighted least squares on (c_0, c_1) for every decay at once: the 2 x 2 normal
        # equations, one row of the grid a decay
        x = np.exp(-DECAYS[:, None] * z[None, :])
        s0, s1 = float(np.sum(ww)), x @ ww
        s11, sy, s1y = (x * x) @ ww, float(np.sum(ww * y)), x @ (ww * y)
        det = s0 * s11 - s1 * s1
        ok = det > 1e-12 * s0 * np.maximum(s11, 1e-300)
        det = np.where(ok, det, 1.0)
        c0 = (s11 * sy - s1 * s1y) / det
        c1 = (s0 * s1y - s1 * sy) / det
        residual = ((y[None, :] - c0[:, None] - c1[:, None] * x) ** 2) @ ww
        residual = np.where(ok & (c0 >= 0.0) & (c1 >= 0.0), residual, np.inf)
        k = int(np.argmin(residual))
        if not math.isfinite(residual[k]) or residual[k] > (1.0 - EXPLAINED_SHARE) * told_residual:
            return scaled
        return CurveFit(float(c0[k]), float(c1[k]), float(DECAYS[k]), True)
