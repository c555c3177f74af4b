"""The string, the BHA and the top identified from the surface echo and the bit's
equation of motion.

**tau and Z from the surface echo.**  While the bit is stuck its end of the string is fixed
and reflects the down-going wave with the sign changed: the up-going wave at the top is the
down-going one of 2 tau earlier, negated.  At the top the waves are (v +- S / Z) / 2, so

    v(t) + v(t - 2 tau) = (S(t) - S(t - 2 tau)) / Z

over every instant whose echo met a stuck bit (the bit stuck at t - tau, inside its stuck
phase by ``ECHO_MARGIN_S``).  The surface channels alone give tau and Z, so a delay both went
through before export (a filter) does not bias them.  Z is fitted for each tau of a scan over
[tau/4, 4 tau] of the prior's, and tau refined about the best fit.

**I_B from the bit's equation of motion.**  In travelling waves
(:mod:`plant_emulator.kernel`) the string delivers to the bit the
torque Z (2 b(t) - z(t)), b(t) the down-going wave the top launched tau earlier; at the top
the string-top speed v and the surface torque S give that wave as (v + S / Z) / 2.  The
bit's equation of motion becomes linear in I_B and Z once tau is fixed:

    S(t - tau) - T(t) = I_B z'(t) + Z (z(t) - v(t - tau)),

T the torque on bit.  It is fitted over the usable samples (stick and slip alike: a stuck
bit has z = z' = 0 and T the string's torque), on the filtered channels (one zero-phase
filter keeps a linear relation between them), with one pass that drops samples beyond
``OUTLIER_SIGMAS`` robust deviations (glitches the cleaning left), for each tau of a scan
over [tau/4, 4 tau] of the prior's, and refined about the best.  From tau, Z and the prior's
length L and shear modulus G: I = Z tau / L, G J = Z L / tau (the stiffness G J / L = Z / tau).
The top's damping c_a and the motor speed Omega0 follow from the top's boundary condition
S = c_a (Omega0 - v) while the motor turns at a steady speed.  Intervals: 2.5 and 97.5
percentiles over bootstrap resamples of ``BLOCK_S`` blocks of samples.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hil.calibration.bootstrap import (
    MIN_GROUPS,
    block_labels,
    percentiles,
    resampled,
    time_blocks,
)
from hil.calibration.cleaning import CleanLog
from hil.calibration.friction_fit import NoFitError, r_squared
from rigkit.well import Well

OUTLIER_SIGMAS = 5.0
ECHO_MARGIN_S = 0.05
MIN_ECHO_SAMPLES = 200
MAX_LAG_S = 0.05
LAG_GRID = np.linspace(-MAX_LAG_S, MAX_LAG_S, 41)  # the surface channels' lags scanned
TAU_SCAN = 160
BLOCK_S = 2.0
BOOTSTRAP_FITS = 200


@dataclass
class StringFit:
    tau_s: float
    impedance_n_m_s: float
    bha_inertia_kg_m2: float
    r2: float
    samples: int
    method: str
    echo_r2: float | None = None
    surface_lag_s: float = 0.0
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)

    def well_keys(self, prior: Well) -> dict[str, float]:
        return string_keys(self.tau_s, self.impedance_n_m_s, self.bha_inertia_kg_m2, prior)

    @property
    def stiffness_n_m_rad(self) -> float:
        return self.impedance_n_m_s / self.tau_s

    def describe(self) -> str:
        return (
            f"tau {self.tau_s:.4g} s, Z {self.impedance_n_m_s:.4g} N m s, stiffness "
            f"{self.stiffness_n_m_rad:.4g} N m/rad, I_B {self.bha_inertia_kg_m2:.4g} kg m^2, "
            f"surface lag {1e3 * self.surface_lag_s:.3g} ms (R^2 {self.r2:.4f}; {self.method})"
        )

    def details(self) -> dict[str, object]:
        return {
            "method": self.method,
            "tau_s": self.tau_s,
            "impedance_n_m_s": self.impedance_n_m_s,
            "stiffness_n_m_rad": self.stiffness_n_m_rad,
            "bha_inertia_kg_m2": self.bha_inertia_kg_m2,
            "surface_lag_s": self.surface_lag_s,
            "r2": self.r2,
            "echo_r2": self.echo_r2,
        }


def string_keys(tau: float, impedance: float, bha: float, prior: Well) -> dict[str, float]:
    gj = impedance * prior.length_m / tau
    return {
        "string.inertia_per_length_kg_m": impedance * tau / prior.length_m,
        "string.polar_moment_m4": gj / prior.shear_modulus_pa,
        "bha.inertia_kg_m2": bha,
    }


@dataclass(frozen=True)
class TopFit:
    damping_n_m_s: float
    omega0_rad_s: float
    r2: float


def _rows(
    cleaned: CleanLog, window: tuple[float, float], tau: float, lag: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The equation of motion's regressors (z', z - v(t - tau)), its left-hand side and the
    samples they come from; the surface channels read ``lag`` later than the bit's."""
    f = cleaned.filtered
    t = cleaned.t
    back = t - tau + lag
    usable = cleaned.usable(window) & (back >= t[0])
    v_back = np.interp(back, t, f["surface_speed"])
    s_back = np.interp(back, t, f["surface_torque"])
    z = f["bit_speed"]
    zdot = np.gradient(z, t)
    y = s_back - f["torque_on_bit"]
    a = np.column_stack([zdot, z - v_back])
    return a[usable], y[usable], np.flatnonzero(usable)


def _solve(a: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares, then again without the outliers; the coefficients and the rows kept."""
    coef = np.linalg.lstsq(a, y, rcond=None)[0]
    residual = y - a @ coef
    spread = 1.4826 * np.median(np.abs(residual - np.median(residual)))
    keep = np.abs(residual) <= max(OUTLIER_SIGMAS * spread, 1e-12)
    return np.linalg.lstsq(a[keep], y[keep], rcond=None)[0], keep


def _score(cleaned: CleanLog, window: tuple[float, float], tau: float) -> float:
    a, y, _ = _rows(cleaned, window, tau)
    if y.size < 20:
        return -np.inf
    coef, keep = _solve(a, y)
    return r_squared(y[keep], a[keep] @ coef)


def _echo_rows(
    cleaned: CleanLog, window: tuple[float, float], tau: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S(t) - S(t - 2 tau), v(t) + v(t - 2 tau)) over the instants whose echo met a stuck
    bit, and those instants' indices."""
    from scipy.ndimage import binary_erosion

    t = cleaned.t
    margin = max(1, round(ECHO_MARGIN_S * cleaned.log.rate_hz))
    inner = binary_erosion(cleaned.stuck & cleaned.usable(window), iterations=margin)
    met = np.interp(t - tau, t, inner.astype(float)) > 0.999
    met &= (t - 2.0 * tau >= t[0]) & cleaned.usable(window)
    v, s = cleaned.filtered["surface_speed"], cleaned.filtered["surface_torque"]
    v_echo = np.interp(t - 2.0 * tau, t, v)
    s_echo = np.interp(t - 2.0 * tau, t, s)
    return (s - s_echo)[met], (v + v_echo)[met], np.flatnonzero(met)


def _echo_fit(cleaned: CleanLog, window: tuple[float, float], tau: float) -> tuple[float, float]:
    """R^2 and Z of the echo at ``tau``."""
    x, y, _ = _echo_rows(cleaned, window, tau)
    if y.size < MIN_ECHO_SAMPLES or not np.any(x):
        return -np.inf, float("nan")
    inverse = float(x @ y / (x @ x))
    return r_squared(y, inverse * x), 1.0 / inverse if inverse > 0.0 else float("nan")


Rows = tuple[np.ndarray, np.ndarray, np.ndarray]  # (a, y, sample index) of a = y


def _fit_at_best_lag(
    rows: Callable[[float], Rows], min_rows: int = 0
) -> tuple[float, Rows, np.ndarray, np.ndarray, float]:
    """The lag over ``LAG_GRID`` whose ``rows(lag)`` the robust fit explains best (fewer
    than ``min_rows`` rows: not a candidate), and at it the rows, the coefficients, the
    samples kept and the R^2."""

    def score(lag: float) -> float:
        a, y, _ = rows(lag)
        if y.size < min_rows:
            return -np.inf
        coef, keep = _solve(a, y)
        return r_squared(y[keep], a[keep] @ coef)

    lag = _best_tau(score, LAG_GRID, MAX_LAG_S)
    a, y, index = rows(lag)
    coef, keep = _solve(a, y)
    return lag, (a, y, index), coef, keep, r_squared(y[keep], a[keep] @ coef)


def _best_tau(score: Callable[[float], float], grid: np.ndarray, scale: float) -> float:
    from scipy.optimize import minimize_scalar

    scores = np.array([score(tau) for tau in grid])
    if not np.isfinite(scores).any():
        return float("nan")
    best = int(np.nanargmax(scores))
    lo, hi = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    found = minimize_scalar(
        lambda x: -score(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-5 * scale}
    )
    return float(found.x)


def _tau_grid(cleaned: CleanLog, prior: Well) -> np.ndarray:
    tau0 = prior.constants().tau
    span = cleaned.log.span
    grid = tau0 * np.geomspace(0.25, 4.0, TAU_SCAN)
    grid = grid[grid < 0.25 * (span[1] - span[0])]
    if not grid.size:
        raise NoFitError("the log is shorter than four times the string's delay")
    return grid


def fit_echo(
    cleaned: CleanLog, window: tuple[float, float], prior: Well
) -> tuple[float, float, float | None]:
    """tau, Z and the R^2 of the surface echo (NaN, NaN, None when no echo is seen: the bit
    never stuck long enough)."""
    grid = _tau_grid(cleaned, prior)
    tau = _best_tau(lambda x: _echo_fit(cleaned, window, x)[0], grid, prior.constants().tau)
    if not np.isfinite(tau):
        return float("nan"), float("nan"), None
    r2, impedance = _echo_fit(cleaned, window, tau)
    return tau, impedance, r2 if np.isfinite(impedance) else None


def fit_string(
    cleaned: CleanLog, window: tuple[float, float], prior: Well, seed: int = 0
) -> StringFit:
    """tau, Z and I_B of the module's docstring."""
    grid = _tau_grid(cleaned, prior)
    tau0 = prior.constants().tau
    tau, impedance, echo_r2 = fit_echo(cleaned, window, prior)
    lag = 0.0
    if np.isfinite(impedance):
        method = "surface echo (tau, Z), equation of motion (I_B, surface lag)"

        def inertia_rows(lag: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            a, y, index = _rows(cleaned, window, tau, lag)
            return a[:, :1], y - impedance * a[:, 1], index

        lag, (a, y, index), coef, keep, r2 = _fit_at_best_lag(inertia_rows)
        inertia = float(coef[0])
    else:
        method = "equation of motion (tau, Z, I_B)"
        echo_r2 = None
        tau = _best_tau(lambda x: _score(cleaned, window, x), grid, tau0)
        a, y, index = _rows(cleaned, window, tau)
        coef, keep = _solve(a, y)
        inertia, impedance = float(coef[0]), float(coef[1])
        r2 = r_squared(y[keep], a[keep] @ coef)
    if not (inertia > 0.0 and impedance > 0.0):
        raise NoFitError(
            f"the bit's equation of motion gives I_B = {inertia:.4g} kg m^2 and "
            f"Z = {impedance:.4g} N m s: the log does not identify the string"
        )
    fit = StringFit(tau, impedance, inertia, r2, int(keep.sum()), method, echo_r2, lag)
    if echo_r2 is None:
        fit.intervals = _bootstrap(a[keep], y[keep], cleaned.t[index[keep]], tau, prior, seed)
    else:
        fit.intervals = _bootstrap_echo(cleaned, window, fit, prior, seed)
    return fit


def _bootstrap(
    a: np.ndarray, y: np.ndarray, t: np.ndarray, tau: float, prior: Well, seed: int
) -> dict[str, tuple[float, float]]:
    """Intervals of the equation of motion's I_B and Z (tau held)."""
    return _lstsq_intervals(
        a, y, t, seed, lambda c: string_keys(tau, float(c[1]), float(c[0]), prior)
    )


def _lstsq_intervals(
    a: np.ndarray,
    y: np.ndarray,
    t: np.ndarray,
    seed: int,
    keys: Callable[[np.ndarray], dict[str, float]],
) -> dict[str, tuple[float, float]]:
    """Intervals of ``keys`` of the least-squares coefficients of a = y refitted on
    resamples of ``BLOCK_S`` blocks; draws whose coefficients are not both positive left
    out."""
    blocks = time_blocks(t, BLOCK_S)
    if len(blocks) < MIN_GROUPS:
        return {}
    draws = []
    for index in resampled(blocks, BOOTSTRAP_FITS, seed):
        coef = np.linalg.lstsq(a[index], y[index], rcond=None)[0]
        if coef[0] > 0.0 and coef[1] > 0.0:
            draws.append(keys(coef))
    return percentiles(draws)


def _bootstrap_echo(
    cleaned: CleanLog, window: tuple[float, float], fit: StringFit, prior: Well, seed: int
) -> dict[str, tuple[float, float]]:
    """Intervals of Z (the echo's) and I_B (the equation of motion's with that Z), the
    same blocks drawn for both; tau and the lag held."""
    t = cleaned.t
    x, y_echo, echo_index = _echo_rows(cleaned, window, fit.tau_s)
    a, y, index = _rows(cleaned, window, fit.tau_s, fit.surface_lag_s)
    _, keep = _solve(a[:, :1], y - fit.impedance_n_m_s * a[:, 1])  # the point fit's samples
    a, y, index = a[keep], y[keep], index[keep]
    echo_blocks = block_labels(t[echo_index], BLOCK_S, t[0])
    motion_blocks = block_labels(t[index], BLOCK_S, t[0])
    names = np.unique(motion_blocks)
    if names.size < 3:
        return {}
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(BOOTSTRAP_FITS):
        picked = rng.choice(names, names.size)
        counts = np.bincount(picked - names.min(), minlength=names.max() - names.min() + 1)
        we = counts[np.clip(echo_blocks - names.min(), 0, counts.size - 1)].astype(float)
        wm = counts[motion_blocks - names.min()].astype(float)
        if not (we.any() and wm.any()):
            continue
        inverse = float(np.sum(we * x * y_echo) / np.sum(we * x * x))
        if inverse <= 0.0:
            continue
        impedance = 1.0 / inverse
        rhs = y - impedance * a[:, 1]
        inertia = float(np.sum(wm * a[:, 0] * rhs) / np.sum(wm * a[:, 0] ** 2))
        if inertia > 0.0:
            draws.append(string_keys(fit.tau_s, impedance, inertia, prior))
    return percentiles(draws)


def spring_torque(cleaned: CleanLog, fit: LumpedFit, torque_lag_s: float) -> np.ndarray:
    """A lumped string's torque k theta = T + I_eq z' from the bit's channels (the surface
    torque a log without one would have shown)."""
    f, t = cleaned.filtered, cleaned.t
    torque = np.interp(t + torque_lag_s, t, f["torque_on_bit"])
    return torque + fit.inertia_kg_m2 * np.gradient(f["bit_speed"], t)


def fit_top(
    cleaned: CleanLog, window: tuple[float, float], surface_torque: np.ndarray | None = None
) -> TopFit:
    """c_a and Omega0 from S = c_a (Omega0 - v) over the usable samples, with one pass that
    drops those beyond ``OUTLIER_SIGMAS`` robust deviations (the motor stopped before the
    bit did, at a stall's start).  ``surface_torque``: S when the log has none (a lumped
    string's, from :func:`spring_torque`); a motor on its torque-speed line of slope s shows
    as c_a = s."""
    usable = cleaned.usable(window)
    v = cleaned.filtered["surface_speed"][usable]
    torque = cleaned.filtered["surface_torque"] if surface_torque is None else surface_torque
    s = torque[usable]
    if v.size < 20 or np.std(v) <= 0.0:
        raise NoFitError("the string's top never changes speed: its damping cannot be seen")
    (slope, intercept), keep = _solve(np.column_stack([v, np.ones(v.size)]), s)
    damping = -float(slope)
    if damping <= 0.0:
        raise NoFitError(f"the surface torque rises with the top's speed (slope {slope:.4g} N m s)")
    r2 = r_squared(s[keep], intercept + slope * v[keep])
    return TopFit(damping, float(intercept) / damping, r2)


@dataclass
class LumpedFit:
    """A lumped string's stiffness k and inertia I_eq = I_B + I L / 3 (see
    :func:`fit_lumped`)."""

    stiffness_n_m_rad: float
    inertia_kg_m2: float
    surface_lag_s: float
    r2: float
    samples: int
    from_bit: bool = False  # no surface torque: the spring seen through the bit's torque
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def method(self) -> str:
        if self.from_bit:
            return "lumped, no surface torque: T' = k (v - z) - I_eq z''"
        return "lumped: S' = k (v - z), I_eq z' = S - T"

    def well_keys(self, prior: Well) -> dict[str, float]:
        return lumped_keys(self.stiffness_n_m_rad, self.inertia_kg_m2, prior)

    def describe(self) -> str:
        return (
            f"stiffness {self.stiffness_n_m_rad:.4g} N m/rad, I_eq {self.inertia_kg_m2:.4g} "
            f"kg m^2, surface lag {1e3 * self.surface_lag_s:.3g} ms (R^2 {self.r2:.4f}; "
            f"{self.method})"
        )

    def details(self) -> dict[str, object]:
        return {
            "method": self.method,
            "stiffness_n_m_rad": self.stiffness_n_m_rad,
            "inertia_kg_m2": self.inertia_kg_m2,
            "surface_lag_s": self.surface_lag_s,
            "r2": self.r2,
        }


def lumped_keys(stiffness: float, inertia: float, prior: Well) -> dict[str, float]:
    """J from k = G J / L, and I_B = I_eq - I L / 3 (the string's I kept: only the sum is
    seen)."""
    return {
        "string.polar_moment_m4": stiffness * prior.length_m / prior.shear_modulus_pa,
        "bha.inertia_kg_m2": inertia - prior.inertia_per_length_kg_m * prior.length_m / 3.0,
    }


def _lumped_rows(
    cleaned: CleanLog, window: tuple[float, float], lag: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(v - z, S', z', S - T) over the usable samples, the surface channels read ``lag``
    later than the bit's; and the samples' indices."""
    f = cleaned.filtered
    t = cleaned.t
    ahead = t + lag
    usable = cleaned.usable(window) & (ahead >= t[0]) & (ahead <= t[-1])
    s = np.interp(ahead, t, f["surface_torque"])
    v = np.interp(ahead, t, f["surface_speed"])
    z = f["bit_speed"]
    twist_rate = (v - z)[usable]
    spring_rate = np.gradient(s, t)[usable]
    zdot = np.gradient(z, t)[usable]
    net = (s - f["torque_on_bit"])[usable]
    return twist_rate, spring_rate, zdot, net, np.flatnonzero(usable)


def _through_origin(x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The slope of y = c x, after one pass without the residuals over ``OUTLIER_SIGMAS``
    robust deviations; its R^2 and the samples kept."""
    coef, keep = _solve(x[:, None], y)
    return float(coef[0]), r_squared(y[keep], x[keep] * coef[0]), keep


def fit_lumped(
    cleaned: CleanLog, window: tuple[float, float], prior: Well, seed: int = 0
) -> LumpedFit:
    """The lumped mode of :mod:`plant_emulator.kernel` read off the log: the spring carries
    the surface torque, S = k theta, so S' = k (v - z); the bit's equation of motion is
    I_eq z' = S - T.  Both are fitted through the origin on the filtered channels, the lag of
    the surface channels behind the downhole ones the one that fits S' best."""

    def stiffness_score(lag: float) -> float:
        twist_rate, spring_rate, *_ = _lumped_rows(cleaned, window, lag)
        if twist_rate.size <= 20:
            return -np.inf
        return _through_origin(twist_rate, spring_rate)[1]

    lag = _best_tau(stiffness_score, LAG_GRID, MAX_LAG_S)
    twist_rate, spring_rate, zdot, net, index = _lumped_rows(cleaned, window, lag)
    stiffness, r2, k_keep = _through_origin(twist_rate, spring_rate)
    inertia, _, i_keep = _through_origin(zdot, net)
    if not (stiffness > 0.0 and inertia > 0.0):
        raise NoFitError(
            f"the lumped string's equations give k = {stiffness:.4g} N m/rad and I_eq = "
            f"{inertia:.4g} kg m^2: the log does not identify the string"
        )
    fit = LumpedFit(stiffness, inertia, lag, r2, int(index.size))
    blocks = time_blocks(cleaned.t[index], BLOCK_S, cleaned.t[0])
    if len(blocks) >= MIN_GROUPS:
        draws = []
        for pick in resampled(blocks, BOOTSTRAP_FITS, seed):
            a, b = pick[k_keep[pick]], pick[i_keep[pick]]
            k = float(twist_rate[a] @ spring_rate[a] / (twist_rate[a] @ twist_rate[a]))
            i_eq = float(zdot[b] @ net[b] / (zdot[b] @ zdot[b]))
            if k > 0.0 and i_eq > 0.0:
                draws.append(lumped_keys(k, i_eq, prior))
        fit.intervals = percentiles(draws)
    return fit


def _unbridged(cleaned: CleanLog, channel: str) -> np.ndarray:
    """``channel`` filtered as every channel is, but from the log as recorded: a derivative of
    a bridge (a straight line where a sample was masked) is the bridge's.  Bridged where the
    recording is not a number."""
    from hil.calibration.cleaning import bridge, lowpass

    recorded = cleaned.log.channels[channel]
    values = bridge(recorded, ~np.isfinite(recorded))
    return lowpass({channel: values}, cleaned.log.rate_hz, cleaned.cutoff_hz)[channel]


def fit_lumped_from_bit(
    cleaned: CleanLog,
    window: tuple[float, float],
    prior: Well,
    seed: int = 0,
    torque_lag_s: float = 0.0,
) -> LumpedFit:
    """A lumped string from the bit's channels and the top's speed alone (no surface torque,
    a lab rig's usual log): the spring's torque k theta = T + I_eq z' changes as
    k (v - z), so T' = k (v - z) - I_eq z'', fitted on the filtered channels (the torque
    read ``torque_lag_s`` after the bit speed, as the friction found; the top's lag the
    one that fits best)."""
    f, t = cleaned.filtered, cleaned.t
    z = f["bit_speed"]
    zdot = np.gradient(z, t)
    zddot = np.gradient(zdot, t)
    torque = _unbridged(cleaned, "torque_on_bit")
    torque_rate = np.gradient(np.interp(t + torque_lag_s, t, torque), t)

    def rows(lag: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ahead = t + lag
        usable = cleaned.usable(window) & (ahead <= t[-1]) & (t + torque_lag_s <= t[-1])
        v = np.interp(ahead, t, f["surface_speed"])
        a = np.column_stack([(v - z)[usable], -zddot[usable]])
        return a, torque_rate[usable], np.flatnonzero(usable)

    lag, (a, y, index), coef, keep, r2 = _fit_at_best_lag(rows, min_rows=21)
    stiffness, inertia = float(coef[0]), float(coef[1])
    if not (stiffness > 0.0 and inertia > 0.0):
        raise NoFitError(
            f"the lumped string's equations give k = {stiffness:.4g} N m/rad and I_eq = "
            f"{inertia:.4g} kg m^2: the log does not identify the string"
        )
    fit = LumpedFit(stiffness, inertia, lag, r2, int(keep.sum()), from_bit=True)
    fit.intervals = _lstsq_intervals(
        a[keep],
        y[keep],
        t[index[keep]],
        seed,
        lambda c: lumped_keys(float(c[0]), float(c[1]), prior),
    )
    return fit
