"""The bit's friction (4)-(5) identified from the slip phases of a log.

On every usable sample where the bit slides (outside stalls, no glitch in the bit speed or
the torque on bit), the measured torque on bit is fitted by

    T(z) = c_b z + W R_b (mu_cb + (mu_sb - mu_cb) exp(-g z)),     g = gamma_b / v_f,

W the measured weight on bit (``scale_by_wob``) or the prior well's constant, R_b the
prior's bit radius, by bounded least squares (:func:`scipy.optimize.least_squares`,
mu_cb <= mu_sb by construction).  Only the ratio g = gamma_b / v_f of (5) enters the
law: the prior's gamma_b is kept and v_f identified from it.  Without a WOB channel only
the products W mu are seen, and the mu are stated at the prior's WOB.  Two starts (the
prior's law, and one read off the data) are fitted and the better kept.  The torque and WOB
channels may lag the bit speed (a filter one went through before export): the lag, scanned
over +-``MAX_LAG_S`` in steps of ``LAG_STEP_S``, is the one that fits best, and is reported.
R^2 is that of the torque on bit over the slip samples of the fit and of the held-out
window; the intervals are the 2.5 and 97.5 percentiles of fits to bootstrap resamples of
whole slip phases.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hil.calibration.bootstrap import MIN_GROUPS, percentiles, resampled
from hil.calibration.cleaning import CleanLog, runs
from rigkit.well import Well

BOOTSTRAP_FITS = 100
MAX_LAG_S = 0.05  # the torque and WOB channels read up to this much after the bit speed
LAG_STEP_S = 0.002
LAG_SCAN_SAMPLES = 3000  # the lag is scanned on this many slip samples, then fitted on all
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
    torque_lag_s: float = 0.0
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)


def slip_samples(cleaned: CleanLog, window: tuple[float, float]) -> np.ndarray:
    """Usable samples of ``window`` where the bit slides forward, free of glitches."""
    mask = cleaned.usable(window) & ~cleaned.stuck
    for channel in ("bit_speed", "torque_on_bit", "wob"):
        if channel in cleaned.glitches:
            mask &= ~cleaned.glitches[channel]
    return mask & (cleaned.raw["bit_speed"] > cleaned.stick_threshold_rad_s)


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
    index = np.flatnonzero(fit_mask)

    def fitted(lag: int, stride: int = 1) -> tuple[np.ndarray, float]:
        """The best of the fits from the prior's law and from one read off the data, with
        the torque and WOB ``lag`` samples after the bit speed (on every ``stride``-th slip
        sample); and its R^2."""
        i = _lag_within(index, lag, z_all.size)[::stride]
        z, tob, wob = z_all[i], tob_all[i + lag], wob_all[i + lag]
        best, best_r2 = None, -np.inf
        for start in _starts(z, tob, wob, prior):
            x = _fit(z, tob, wob, start, prior)
            r2 = r_squared(tob, _law(x, prior).torque(z, wob))
            if r2 > best_r2:
                best, best_r2 = x, r2
        assert best is not None
        return best, best_r2

    step_s = 1.0 / cleaned.log.rate_hz
    lags = range(
        -round(MAX_LAG_S / step_s),
        round(MAX_LAG_S / step_s) + 1,
        max(1, round(LAG_STEP_S / step_s)),
    )
    scan = max(1, index.size // LAG_SCAN_SAMPLES)
    lag = max(lags, key=lambda k: fitted(k, scan)[1])
    x, r2_fit = fitted(lag)
    law = _law(x, prior)
    r2_holdout, n_holdout = None, 0
    if holdout_window is not None:
        hold = _lag_within(np.flatnonzero(slip_samples(cleaned, holdout_window)), lag, z_all.size)
        n_holdout = int(hold.size)
        if n_holdout >= MIN_SLIP_SAMPLES:
            predicted = law.torque(z_all[hold], wob_all[hold + lag])
            r2_holdout = r_squared(tob_all[hold + lag], predicted)
    fit = FrictionFit(
        law, scale_by_wob, r2_fit, r2_holdout, int(index.size), n_holdout, lag * step_s
    )
    shifted = np.roll(tob_all, -lag), np.roll(wob_all, -lag)
    fit.intervals = _bootstrap(fit_mask, z_all, shifted[0], shifted[1], x, prior, seed)
    return fit


def _lag_within(index: np.ndarray, lag: int, size: int) -> np.ndarray:
    """The samples of ``index`` whose torque and WOB ``lag`` samples later are in the log."""
    return index[(index + lag >= 0) & (index + lag < size)]


def _starts(z: np.ndarray, tob: np.ndarray, wob: np.ndarray, prior: Well) -> list[np.ndarray]:
    """The prior's law, and one read off the data: mu_cb the friction of the fastest tenth of
    the samples, mu_sb that of the slowest, the prior's decay."""
    g = prior.stribeck_decay / prior.stribeck_velocity_rad_s
    mu = (tob - prior.bit_viscous_damping_n_m_s * z) / (wob * prior.bit_radius_m)
    fast, slow = z >= np.percentile(z, 90), z <= np.percentile(z, 10)
    mu_c = float(np.clip(np.median(mu[fast]), 1e-4, 0.99))
    mu_s = float(np.clip(np.median(mu[slow]), mu_c, 0.999))
    return [
        np.array(
            [
                prior.mu_coulomb,
                prior.mu_static - prior.mu_coulomb,
                g,
                prior.bit_viscous_damping_n_m_s,
            ]
        ),
        np.array([mu_c, mu_s - mu_c, g, 0.0]),
    ]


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
    if len(phases) < MIN_GROUPS:
        return {}
    stride = max(1, int(mask.sum()) // BOOTSTRAP_SAMPLES)
    draws = []
    for picked in resampled(phases, BOOTSTRAP_FITS, seed):
        index = picked[::stride]
        law = _law(_fit(z[index], tob[index], wob[index], x, prior), prior)
        draws.append(law.well_keys(prior))
    return percentiles(draws)
