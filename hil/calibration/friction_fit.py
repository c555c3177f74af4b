"""The bit's friction (4)-(5) identified from the slip phases of a log.

On every usable sample where the bit slides (outside stalls, no glitch in the bit speed or
the torque on bit), the measured torque on bit is fitted by

    T(z) = c_b z + W R_b (mu_cb + (mu_sb - mu_cb) exp(-g z)),     g = gamma_b / v_f,

W the measured weight on bit (``scale_by_wob``) or the prior well's constant, R_b the
prior's bit radius, by bounded least squares (:func:`scipy.optimize.least_squares`,
mu_cb <= mu_sb by construction).  Only the ratio g = gamma_b / v_f of (5) enters the
law: the prior's gamma_b is kept and v_f identified from it.  Without a WOB channel only
the products W mu are seen, and the mu are stated at the prior's WOB.  R^2 is that of the
torque on bit over the slip samples of the fit and of the held-out window; the intervals
are the 2.5 and 97.5 percentiles of fits to bootstrap resamples of whole slip phases.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hil.calibration.cleaning import CleanLog, runs
from rigkit.well import Well

BOOTSTRAP_FITS = 100
BOOTSTRAP_SAMPLES = 3000
MIN_SLIP_SAMPLES = 30


class NoFitError(RuntimeError):
    """The log holds nothing a fit could use (exit 1)."""


@dataclass(frozen=True)
class FrictionLaw:
    mu_static: float
    mu_coulomb: float
    decay_per_rad_s: float  # g = gamma_b / v_f
    viscous_n_m_s: float
    bit_radius_m: float

    def torque(self, z: np.ndarray, wob: np.ndarray | float) -> np.ndarray:
        speed = np.abs(z)
        mu = self.mu_coulomb + (self.mu_static - self.mu_coulomb) * np.exp(
            -self.decay_per_rad_s * speed
        )
        return self.viscous_n_m_s * z + np.asarray(wob) * self.bit_radius_m * mu * np.sign(z)

    def well_keys(self, prior: Well) -> dict[str, float]:
        return {
            "bit.mu_static": self.mu_static,
            "bit.mu_coulomb": self.mu_coulomb,
            "bit.stribeck_velocity_rad_s": prior.stribeck_decay / self.decay_per_rad_s,
            "bit.viscous_damping_n_m_s": self.viscous_n_m_s,
        }


@dataclass
class FrictionFit:
    law: FrictionLaw
    scaled_by_wob: bool
    r2_fit: float
    r2_holdout: float | None
    samples_fit: int
    samples_holdout: int
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)


def slip_samples(cleaned: CleanLog, window: tuple[float, float]) -> np.ndarray:
    """Usable samples of ``window`` where the bit slides forward, free of glitches."""
    mask = cleaned.usable(window) & ~cleaned.stuck
    for channel in ("bit_speed", "torque_on_bit", "wob"):
        if channel in cleaned.glitches:
            mask &= ~cleaned.glitches[channel]
    return mask & (cleaned.raw["bit_speed"] > cleaned.stick_threshold_rad_s)


def percentiles(draws: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Each key's 2.5 and 97.5 percentiles over the bootstrap draws."""
    if not draws:
        return {}
    return {
        key: (
            float(np.percentile([d[key] for d in draws], 2.5)),
            float(np.percentile([d[key] for d in draws], 97.5)),
        )
        for key in draws[0]
    }


def r_squared(observed: np.ndarray, predicted: np.ndarray) -> float:
    total = float(np.sum((observed - observed.mean()) ** 2))
    return 1.0 - float(np.sum((observed - predicted) ** 2)) / total if total > 0.0 else float("nan")


def _fit(
    z: np.ndarray, torque: np.ndarray, wob: np.ndarray, start: np.ndarray, prior: Well
) -> np.ndarray:
    from scipy.optimize import least_squares

    radius = prior.bit_radius_m
    scale = max(float(np.std(torque)), 1e-9)
    g_lo, g_hi = prior.stribeck_decay / 100.0, prior.stribeck_decay / 1e-3

    def residual(x: np.ndarray) -> np.ndarray:
        mu_c, rise, g, c_b = x
        mu = mu_c + rise * np.exp(-g * z)
        return (c_b * z + wob * radius * mu - torque) / scale

    lower = [1e-4, 0.0, g_lo, 0.0]
    upper = [0.999, 0.999, g_hi, 1e6]
    x0 = np.clip(start, lower, upper)
    result = least_squares(residual, x0, bounds=(lower, upper), x_scale="jac")
    return result.x


def _law(x: np.ndarray, prior: Well) -> FrictionLaw:
    mu_c, rise, g, c_b = (float(v) for v in x)
    return FrictionLaw(min(mu_c + rise, 0.999), mu_c, g, c_b, prior.bit_radius_m)


def fit_friction(
    cleaned: CleanLog,
    fit_window: tuple[float, float],
    holdout_window: tuple[float, float] | None,
    prior: Well,
    scale_by_wob: bool,
    seed: int = 0,
) -> FrictionFit:
    """The law of the module's docstring, its R^2 and bootstrap intervals."""
    z_all = cleaned.raw["bit_speed"]
    tob_all = cleaned.raw["torque_on_bit"]
    wob_all = cleaned.raw["wob"] if scale_by_wob else np.full(z_all.size, prior.weight_on_bit_n)
    fit_mask = slip_samples(cleaned, fit_window)
    if fit_mask.sum() < MIN_SLIP_SAMPLES:
        raise NoFitError(
            f"no usable slip phase in the fit window {fit_window[0]:g}:{fit_window[1]:g} s "
            f"({int(fit_mask.sum())} sliding samples)"
        )
    start = np.array(
        [
            prior.mu_coulomb,
            prior.mu_static - prior.mu_coulomb,
            prior.stribeck_decay / prior.stribeck_velocity_rad_s,
            prior.bit_viscous_damping_n_m_s,
        ]
    )
    z, tob, wob = z_all[fit_mask], tob_all[fit_mask], wob_all[fit_mask]
    x = _fit(z, tob, wob, start, prior)
    law = _law(x, prior)
    r2_fit = r_squared(tob, law.torque(z, wob))
    r2_holdout, n_holdout = None, 0
    if holdout_window is not None:
        hold = slip_samples(cleaned, holdout_window)
        n_holdout = int(hold.sum())
        if n_holdout >= MIN_SLIP_SAMPLES:
            r2_holdout = r_squared(tob_all[hold], law.torque(z_all[hold], wob_all[hold]))
    fit = FrictionFit(law, scale_by_wob, r2_fit, r2_holdout, int(fit_mask.sum()), n_holdout)
    fit.intervals = _bootstrap(fit_mask, z_all, tob_all, wob_all, x, prior, seed)
    return fit


def _bootstrap(
    mask: np.ndarray,
    z: np.ndarray,
    tob: np.ndarray,
    wob: np.ndarray,
    x: np.ndarray,
    prior: Well,
    seed: int,
) -> dict[str, tuple[float, float]]:
    phases = [np.arange(a, b) for a, b in runs(mask)]
    if len(phases) < 3:
        return {}
    rng = np.random.default_rng(seed)
    draws: list[dict[str, float]] = []
    total = int(mask.sum())
    stride = max(1, total // BOOTSTRAP_SAMPLES)
    for _ in range(BOOTSTRAP_FITS):
        pick = rng.integers(0, len(phases), len(phases))
        index = np.concatenate([phases[i] for i in pick])[::stride]
        law = _law(_fit(z[index], tob[index], wob[index], x, prior), prior)
        draws.append(law.well_keys(prior))
    return percentiles(draws)
