"""The controller's sensing path, compiled for the study loop: what the law reads, as the
controller's runtime makes it, not the plant's exact history.

Ports of the runtime's own pieces, on float arrays (times in seconds):

* the MWD tool (:class:`plant_emulator.mwd.MwdTool`): a sample on the first plant step at
  or after each sample time, Gaussian noise, quantisation, losses, a latency with its
  jitter, in order when the link is serial;
* the delay line (:class:`controller.delay_line.DelayLine`): the least-squares quadratic on
  the samples within half a window of t - tau (widened up to four times), or the newest
  samples extrapolated for ``max_extrapolation_s``;
* the surface sensors (``[surface]``: offset, gain, white noise) and the surface observer
  (:class:`controller.observer.SurfaceObserver`): z(t - tau) = phi'(t) + psi'(t - 2 tau),
  low-passed, filed at the bit instant less the low-pass's lag, read at its newest;
* fused sensing (:meth:`controller.core.ControllerCore._fuse`): each MWD sample moves the
  observer's bias where the observed bit was steady around the sample's instant.

A line is a pair of arrays (instants, values) with its start and count in ``meta``
(samples come in time order; a late one is put in its place).  The compiled loop
(:mod:`hil.engines.fast_loop`) calls :func:`sense_step` every plant step and
:func:`delayed_value` every control period; a test runs the same scenarios through the
controller's runtime and holds the two to 1 % RMS of the bit speed.
"""

from __future__ import annotations

import math

import numpy as np

from controller.core import FUSION_HORIZON_S
from controller.delay_line import solve_fit
from controller.laws.settings import LawSettings
from controller.safety import SafetySettings
from plant_emulator.config import SurfaceSensorSettings
from plant_emulator.jit import njit
from plant_emulator.mwd import MwdSettings

EXACT, MWD, SURFACE, FUSED = 0, 1, 2, 3
MODES = {"exact": EXACT, "mwd": MWD, "surface": SURFACE, "fused": FUSED}
INTERPOLATED, EXTRAPOLATED, GAP, LOST = 0, 1, 2, 3  # GAP: held over; LOST: fallback
MIN_FIT_SAMPLES = 3
MAX_WIDENING = 4
FUSION_STEADY = 0.02  # controller.core: the observed range around an MWD sample, relative

# parameters
(
    SP_MODE,
    SP_TAU,
    SP_LEAD,
    SP_HALF,
    SP_MAX_EXTRAPOLATION,
    SP_HORIZON,
    SP_MWD_PERIOD,
    SP_MWD_LATENCY,
    SP_MWD_JITTER,
    SP_MWD_NOISE,
    SP_MWD_QUANTUM,
    SP_MWD_DROPOUT,
    SP_MWD_SPREAD,
    SP_MWD_SENDS,
    SP_MWD_IN_ORDER,
    SP_SPEED_BIAS,
    SP_TORQUE_GAIN,
    SP_SPEED_NOISE,
    SP_TORQUE_NOISE,
    SP_ZETA,
    SP_SMOOTHING,
    SP_FUSION_TIME,
    SP_FUSION_WINDOW,
    SP_FUSION_MAX_BIAS,
    SP_SEED,
    SP_BIT_MIN,
    SP_BIT_MAX,
) = range(27)
N_SP = 27
# state
(
    SS_NEXT_SAMPLE,
    SS_SMOOTHED,
    SS_HAS_SMOOTHED,
    SS_LAST_BIT_T,
    SS_BIAS,
    SS_LAST_BIAS_T,
    SS_HAS_BIAS_T,
    SS_LAST_DELIVER,
    SS_SEEDED,
    SS_SURFACE_SPEED,
    SS_SURFACE_TORQUE,
) = range(11)
N_SS = 11
# lines: rows of ``rings`` (instants, values), their start and count in ``meta``
L_PENDING, L_DELAY, L_DOWN, L_OBSERVED, L_FUSE = range(5)
N_LINES = 5
PENDING_DELIVER = 2 * N_LINES  # the pending samples' delivery times: an extra row
N_ROWS = 2 * N_LINES + 1


def path_params(
    mode: str,
    law: LawSettings,
    safety: SafetySettings,
    mwd: MwdSettings,
    surface: SurfaceSensorSettings,
    impedance: float,
    period_s: float,
) -> np.ndarray:
    """The sensing path's parameters (``sp``): ``mode`` is ``exact`` (the plant's history)
    or the law's own sensing; the rest as the controller and the plant are configured."""
    sp = np.zeros(N_SP)
    sp[SP_MODE] = MODES[mode]
    sp[SP_TAU] = law.tau
    sp[SP_LEAD] = law.actuation_lead_s if law.actuation_lead_s >= 0 else 0.5 * period_s
    sp[SP_HALF] = 0.5 * law.derivative_window_s
    sp[SP_MAX_EXTRAPOLATION] = safety.max_extrapolation_s
    sp[SP_HORIZON] = 2.0 * law.tau + 1.0
    if mode == "fused":
        sp[SP_HORIZON] = max(sp[SP_HORIZON], FUSION_HORIZON_S)
    sp[SP_MWD_PERIOD] = 1.0 / mwd.sample_rate_hz
    sp[SP_MWD_LATENCY] = mwd.latency_s
    sp[SP_MWD_JITTER] = mwd.jitter_s
    sp[SP_MWD_NOISE] = mwd.noise_rad_s
    sp[SP_MWD_QUANTUM] = mwd.quantum_rad_s
    sp[SP_MWD_DROPOUT] = mwd.dropout
    sp[SP_MWD_SPREAD] = mwd.period_spread_s
    sp[SP_MWD_SENDS] = 1.0 if mwd.realtime else 0.0
    sp[SP_MWD_IN_ORDER] = 1.0 if mwd.in_order else 0.0
    sp[SP_SPEED_BIAS] = surface.speed_bias_rad_s
    sp[SP_TORQUE_GAIN] = surface.torque_gain
    sp[SP_SPEED_NOISE] = surface.speed_noise_rad_s
    sp[SP_TORQUE_NOISE] = surface.torque_noise_n_m
    sp[SP_ZETA] = impedance
    sp[SP_SMOOTHING] = law.observer_smoothing_s
    sp[SP_FUSION_TIME] = law.fusion_time_s
    sp[SP_FUSION_WINDOW] = law.fusion_window_s
    sp[SP_FUSION_MAX_BIAS] = law.fusion_max_bias_rad_s
    sp[SP_SEED] = (surface.seed * 1_000_003 + mwd.seed) % (2**32)
    sp[SP_BIT_MIN] = safety.bit_speed_min
    sp[SP_BIT_MAX] = safety.bit_speed_max
    return sp


def capacity(sp: np.ndarray, step_s: float) -> int:
    """Room for every line: the densest (the surface samples, one a plant step) over the
    longest horizon, and the MWD samples in flight."""
    horizon = max(sp[SP_HORIZON], 3.0 * sp[SP_TAU]) + 1.0
    in_flight = (sp[SP_MWD_LATENCY] + sp[SP_MWD_JITTER] + 1.0) / sp[SP_MWD_PERIOD]
    return int(max(horizon / step_s, in_flight, sp[SP_HORIZON] / sp[SP_MWD_PERIOD])) + 64


def new_state(capacity: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sensing path's state (``ss``), lines (``rings``) and their ``meta``."""
    ss = np.zeros(N_SS)
    ss[SS_LAST_DELIVER] = -math.inf
    return ss, np.zeros((N_ROWS, capacity)), np.zeros((N_LINES, 2), dtype=np.int64)


@njit(cache=True)
def line_push(rings: np.ndarray, meta: np.ndarray, line: int, t: float, v: float) -> bool:
    """Put (t, v) in its place in the line (a duplicate instant is refused); compacts
    the line to the front of its arrays when it reaches their end."""
    start, count = meta[line, 0], meta[line, 1]
    ts, vs = rings[2 * line], rings[2 * line + 1]
    capacity = ts.shape[0]
    if start + count >= capacity:
        for j in range(count):
            ts[j] = ts[start + j]
            vs[j] = vs[start + j]
        start = 0
        meta[line, 0] = 0
        if count >= capacity:  # full: the oldest goes
            for j in range(count - 1):
                ts[j] = ts[j + 1]
                vs[j] = vs[j + 1]
            count -= 1
    i = start + count
    while i > start and ts[i - 1] > t:
        i -= 1
    if i > start and ts[i - 1] == t:
        return False
    for j in range(start + count, i, -1):
        ts[j] = ts[j - 1]
        vs[j] = vs[j - 1]
    ts[i] = t
    vs[i] = v
    meta[line, 1] = count + 1
    return True


@njit(cache=True)
def line_forget(rings: np.ndarray, meta: np.ndarray, line: int, before: float) -> None:
    ts = rings[2 * line]
    while meta[line, 1] > 0 and ts[meta[line, 0]] < before:
        meta[line, 0] += 1
        meta[line, 1] -= 1


@njit(cache=True)
def _lower(ts: np.ndarray, start: int, count: int, t: float) -> int:
    lo, hi = start, start + count
    while lo < hi:
        mid = (lo + hi) // 2
        if ts[mid] < t:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True)
def _upper(ts: np.ndarray, start: int, count: int, t: float) -> int:
    lo, hi = start, start + count
    while lo < hi:
        mid = (lo + hi) // 2
        if ts[mid] <= t:
            lo = mid + 1
        else:
            hi = mid
    return lo


_solve_fit = njit(cache=True)(solve_fit)


@njit(cache=True)
def fit(ts: np.ndarray, vs: np.ndarray, lo: int, hi: int, t0: float, degree: int) -> tuple:
    """The least-squares polynomial of ``degree`` (1 or 2) in s = t - t0 on samples
    lo..hi-1: its value and slope at s = 0 (controller.delay_line._fit)."""
    span = 0.0
    for j in range(lo, hi):
        span = max(span, abs(ts[j] - t0))
    if span == 0.0:
        span = 1e-9
    n = float(hi - lo)
    s1 = s2 = s3 = s4 = y0 = y1 = y2 = 0.0
    for j in range(lo, hi):
        x = (ts[j] - t0) / span
        y = vs[j]
        s1 += x
        s2 += x * x
        s3 += x * x * x
        s4 += x * x * x * x
        y0 += y
        y1 += x * y
        y2 += x * x * y
    c0, c1 = _solve_fit(n, s1, s2, s3, s4, y0, y1, y2, degree >= 2 and hi - lo >= 3)
    return c0, c1 / span


@njit(cache=True)
def line_evaluate(
    rings: np.ndarray, meta: np.ndarray, line: int, tq: float, half: float, max_ext: float
) -> tuple:
    """z, z' and the kind at ``tq`` (controller.delay_line.DelayLine.evaluate): a gap in
    the samples around it, or none as recent as it, is unavailable as the runtime's
    ``GAP`` and ``LATE``."""
    start, count = meta[line, 0], meta[line, 1]
    ts, vs = rings[2 * line], rings[2 * line + 1]
    if count == 0:
        return 0.0, 0.0, LOST
    newest = ts[start + count - 1]
    if newest >= tq:
        for widening in range(1, MAX_WIDENING + 1):
            w = widening * half
            lo = _lower(ts, start, count, tq - w)
            hi = _upper(ts, start, count, tq + w)
            has_after = hi > start and ts[hi - 1] >= tq
            has_before = lo < start + count and ts[lo] <= tq
            if hi - lo >= MIN_FIT_SAMPLES and has_after and has_before:
                z, zdot = fit(ts, vs, lo, hi, tq, 2)
                return z, zdot, INTERPOLATED
        return 0.0, 0.0, GAP
    if tq - newest <= max_ext:
        lo = _lower(ts, start, count, newest - 2.0 * half)
        if start + count - lo >= 2:
            z, zdot = fit(ts, vs, lo, start + count, tq, 1)
            return z, zdot, EXTRAPOLATED
    return 0.0, 0.0, LOST


@njit(cache=True)
def line_span(rings: np.ndarray, meta: np.ndarray, line: int, t0: float, t1: float) -> tuple:
    """Smallest and largest value taken in [t0, t1], and how many."""
    start, count = meta[line, 0], meta[line, 1]
    ts, vs = rings[2 * line], rings[2 * line + 1]
    lo = _lower(ts, start, count, t0)
    hi = _upper(ts, start, count, t1)
    if hi <= lo:
        return math.nan, math.nan, 0
    low, high = vs[lo], vs[lo]
    for j in range(lo, hi):
        low = min(low, vs[j])
        high = max(high, vs[j])
    return low, high, hi - lo


@njit(cache=True)
def _down_at(rings: np.ndarray, meta: np.ndarray, t: float) -> tuple:
    """psi' at ``t``, linear between samples; (0, False) before the history covers it."""
    start, count = meta[L_DOWN, 0], meta[L_DOWN, 1]
    ts, vs = rings[2 * L_DOWN], rings[2 * L_DOWN + 1]
    if count == 0 or t < ts[start]:
        return 0.0, False
    i = _upper(ts, start, count, t)
    if i >= start + count:
        return vs[start + count - 1], True
    w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
    return vs[i - 1] + w * (vs[i] - vs[i - 1]), True


@njit(cache=True)
def observe_surface(
    sp: np.ndarray, ss: np.ndarray, rings: np.ndarray, meta: np.ndarray, t: float
) -> None:
    """One surface sample at ``t`` into the observer (controller.observer.push)."""
    zeta, tau = sp[SP_ZETA], sp[SP_TAU]
    speed, torque = ss[SS_SURFACE_SPEED], ss[SS_SURFACE_TORQUE]
    count = meta[L_DOWN, 1]
    if count > 0 and t <= rings[2 * L_DOWN, meta[L_DOWN, 0] + count - 1]:
        return
    up = 0.5 * (speed - torque / zeta)
    line_push(rings, meta, L_DOWN, t, 0.5 * (speed + torque / zeta))
    line_forget(rings, meta, L_DOWN, t - 3.0 * tau)
    back, known = _down_at(rings, meta, t - 2.0 * tau)
    if not known:
        return
    bit_t = t - tau
    z = up + back
    smoothing = sp[SP_SMOOTHING]
    if ss[SS_HAS_SMOOTHED] == 0.0 or smoothing <= 0.0:
        ss[SS_SMOOTHED] = z
        ss[SS_HAS_SMOOTHED] = 1.0
    else:
        dt = bit_t - ss[SS_LAST_BIT_T]
        ss[SS_SMOOTHED] += (z - ss[SS_SMOOTHED]) * dt / (smoothing + dt)
    line_push(rings, meta, L_OBSERVED, bit_t - smoothing, ss[SS_SMOOTHED])
    line_forget(rings, meta, L_OBSERVED, bit_t - sp[SP_HORIZON])
    ss[SS_LAST_BIT_T] = bit_t


@njit(cache=True)
def _fuse_due(sp: np.ndarray, ss: np.ndarray, rings: np.ndarray, meta: np.ndarray) -> None:
    """The MWD samples whose surroundings the observer now covers move its bias
    (controller.core._fuse)."""
    count = meta[L_OBSERVED, 1]
    if count == 0:
        return
    newest = rings[2 * L_OBSERVED, meta[L_OBSERVED, 0] + count - 1]
    reach = sp[SP_FUSION_WINDOW]
    while meta[L_FUSE, 1] > 0:
        i = meta[L_FUSE, 0]
        t_sample, z = rings[2 * L_FUSE, i], rings[2 * L_FUSE + 1, i]
        if newest < t_sample + reach:
            return
        meta[L_FUSE, 0] += 1
        meta[L_FUSE, 1] -= 1
        low, high, n = line_span(rings, meta, L_OBSERVED, t_sample - reach, t_sample + reach)
        level = 0.5 * (low + high)
        if n < 3 or high - low > FUSION_STEADY * max(abs(z), 1.0):
            continue
        residual = z - level
        if abs(residual) > sp[SP_FUSION_MAX_BIAS]:
            continue
        spacing = sp[SP_FUSION_TIME]
        if ss[SS_HAS_BIAS_T] > 0.0:
            spacing = max(t_sample - ss[SS_LAST_BIAS_T], 0.0)
            ss[SS_LAST_BIAS_T] = max(t_sample, ss[SS_LAST_BIAS_T])
        else:
            ss[SS_LAST_BIAS_T] = t_sample
            ss[SS_HAS_BIAS_T] = 1.0
        gain = 1.0 - math.exp(-spacing / sp[SP_FUSION_TIME])
        ss[SS_BIAS] += gain * (residual - ss[SS_BIAS])


@njit(cache=True)
def sense_step(
    sp: np.ndarray,
    ss: np.ndarray,
    rings: np.ndarray,
    meta: np.ndarray,
    t: float,
    bit_speed: float,
    speed: float,
    torque: float,
) -> None:
    """One plant step at ``t``: the MWD tool samples and the link delivers what is due;
    the surface sensors read the string's top."""
    if ss[SS_SEEDED] == 0.0:
        np.random.seed(int(sp[SP_SEED]))
        ss[SS_SEEDED] = 1.0
    ss[SS_SURFACE_SPEED] = speed + sp[SP_SPEED_BIAS]
    ss[SS_SURFACE_TORQUE] = torque * sp[SP_TORQUE_GAIN]
    if sp[SP_SPEED_NOISE] > 0.0:
        ss[SS_SURFACE_SPEED] += np.random.normal(0.0, sp[SP_SPEED_NOISE])
    if sp[SP_TORQUE_NOISE] > 0.0:
        ss[SS_SURFACE_TORQUE] += np.random.normal(0.0, sp[SP_TORQUE_NOISE])
    mode = int(sp[SP_MODE])
    if mode in (MWD, FUSED):
        _mwd_sample(sp, ss, rings, meta, t, bit_speed)
        _deliver(sp, ss, rings, meta, t)


@njit(cache=True)
def _mwd_sample(
    sp: np.ndarray, ss: np.ndarray, rings: np.ndarray, meta: np.ndarray, t: float, z: float
) -> None:
    if t < ss[SS_NEXT_SAMPLE] or sp[SP_MWD_SENDS] == 0.0:
        return
    period = sp[SP_MWD_PERIOD]
    if sp[SP_MWD_SPREAD] > 0.0:
        period += np.random.uniform(-sp[SP_MWD_SPREAD], sp[SP_MWD_SPREAD])
    ss[SS_NEXT_SAMPLE] += period
    if ss[SS_NEXT_SAMPLE] <= t:
        ss[SS_NEXT_SAMPLE] = t + period
    if sp[SP_MWD_DROPOUT] > 0.0 and np.random.random() < sp[SP_MWD_DROPOUT]:
        return
    if sp[SP_MWD_NOISE] > 0.0:
        z += np.random.normal(0.0, sp[SP_MWD_NOISE])
    q = sp[SP_MWD_QUANTUM]
    z = round(z / q) * q
    delay = sp[SP_MWD_LATENCY]
    if sp[SP_MWD_JITTER] > 0.0:
        delay += np.random.uniform(-sp[SP_MWD_JITTER], sp[SP_MWD_JITTER])
    deliver = t + max(0.0, delay)
    if sp[SP_MWD_IN_ORDER] > 0.0:
        deliver = max(deliver, ss[SS_LAST_DELIVER])
        ss[SS_LAST_DELIVER] = deliver
    if line_push(rings, meta, L_PENDING, t, z):
        i = meta[L_PENDING, 0]
        j = i + meta[L_PENDING, 1] - 1
        while j > i and rings[2 * L_PENDING, j] != t:
            j -= 1
        rings[PENDING_DELIVER, j] = deliver


@njit(cache=True)
def _deliver(sp: np.ndarray, ss: np.ndarray, rings: np.ndarray, meta: np.ndarray, t: float) -> None:
    """The pending samples due by ``t``, into the delay line (or, fused, to the bias)."""
    start, count = meta[L_PENDING, 0], meta[L_PENDING, 1]
    fused = int(sp[SP_MODE]) == FUSED
    kept = 0
    for j in range(start, start + count):
        if rings[PENDING_DELIVER, j] <= t:
            taken, z = rings[2 * L_PENDING, j], rings[2 * L_PENDING + 1, j]
            if fused:
                line_push(rings, meta, L_FUSE, taken, z)
            else:
                line_push(rings, meta, L_DELAY, taken, z)
                line_forget(rings, meta, L_DELAY, taken - sp[SP_HORIZON])
        else:
            rings[2 * L_PENDING, start + kept] = rings[2 * L_PENDING, j]
            rings[2 * L_PENDING + 1, start + kept] = rings[2 * L_PENDING + 1, j]
            rings[PENDING_DELIVER, start + kept] = rings[PENDING_DELIVER, j]
            kept += 1
    meta[L_PENDING, 1] = kept


@njit(cache=True)
def delayed_value(
    sp: np.ndarray, ss: np.ndarray, rings: np.ndarray, meta: np.ndarray, t: float
) -> tuple:
    """z, z' at t - tau + lead and its kind, as the controller reads them at ``t``; the
    observer takes this period's surface sample first."""
    mode = int(sp[SP_MODE])
    query = t - sp[SP_TAU] + sp[SP_LEAD]
    if mode == MWD:
        return line_evaluate(rings, meta, L_DELAY, query, sp[SP_HALF], sp[SP_MAX_EXTRAPOLATION])
    observe_surface(sp, ss, rings, meta, t)
    if mode == FUSED:
        _fuse_due(sp, ss, rings, meta)
    count = meta[L_OBSERVED, 1]
    if count == 0:
        return 0.0, 0.0, LOST
    newest = rings[2 * L_OBSERVED, meta[L_OBSERVED, 0] + count - 1]
    z, zdot, kind = line_evaluate(rings, meta, L_OBSERVED, min(query, newest), sp[SP_HALF], 0.05)
    if kind >= GAP:
        return z, zdot, kind
    z += ss[SS_BIAS]
    if not (math.isfinite(z) and sp[SP_BIT_MIN] <= z <= sp[SP_BIT_MAX]):
        return 0.0, 0.0, LOST  # the runtime's implausible observer: a fallback
    return z, zdot, kind
