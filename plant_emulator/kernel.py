"""Compiled step of the drillstring model in travelling-wave form (the maths of the stepper).

The neutral equation (3) is integrated through the D'Alembert variables of sec. 2
rather than through (3) itself, so that no derivative of the past is ever needed.
With Z = sqrt(I G J), the downgoing wave arriving at the bit, b(t) = psi'(t - tau),
and the bit speed z(t) obey::

    I_B z'(t) = Z (2 b(t) - z(t)) - T(t) + I_B e(t)                      (bit, BC (2) at L)
    b(t)      = -Upsilon z(t - 2tau) + Upsilon b(t - 2tau) + c Omega(t - tau)
                                                                        (top, BC (2) at 0)
    e(t)      = omega(t) + Upsilon e(t - 2tau)

with c = c_a / (c_a + Z).  Eliminating b gives (3) exactly, the disturbance omega
entering (3) additively as printed.  The string torque on a stuck bit is
D = 2 Z b + I_B e; the bit stays stuck (z = 0 exactly, torque on bit = D) while
|D| <= W_ob R_b mu_sb, and breaks away at the interpolated instant |D| crosses it.
Sliding uses (4)-(5) with the direction of motion held fixed inside each RK4 piece, and a
zero crossing inside a step is located and either sticks or reverses.

Time is discretised with h = 2 tau / N, N even, so that both delays fall on the grid;
b, e and the top-drive speed are taken piecewise linear between grid points.  The
axial model (9) is driven by the torque on bit T(t) - T(t - 2tau) and integrated with
RK4 over the same step.

A **lumped** string (``string.model = "lumped"``: short and lab strings, whose travel time
is a few milliseconds) is one torsional mode instead: a massless spring of stiffness
k = G J / L between the top's coupling c_a and the bit, the string's inertia lumped at the
bit (I_eq = I_B + I L / 3, the Rayleigh share of a uniform shaft), its twist theta::

    theta' = v - z,     v = Omega - k theta / c_a     (the top's condition (2), S = k theta)
    I_eq z' = k theta - T(z) + I_eq e,

stuck while |k theta| <= W_ob R_b mu_sb, on the same grid, outputs and axial model (9)
(T(t) - T(t - 2 tau) with tau the geometry's travel time).

Everything here is numba-compiled and allocation-free; the Python-facing bookkeeping
lives in :mod:`plant_emulator.stepper`.
"""

from __future__ import annotations

import math

import numpy as np

from plant_emulator.jit import njit

# parameter vector layout
P_PSI = 0
P_INV_IB = 1
P_CB = 2
P_WR = 3
P_MUS = 4
P_MUC = 5
P_GV = 6
P_UPS = 7
P_CTOP = 8
P_Z = 9
P_IB = 10
P_H = 11
P_N = 12
P_M = 13
P_M0 = 14
P_C0 = 15
P_K0 = 16
P_MU1 = 17
P_ROP = 18
P_CA = 19
P_LUMPED = 20  # 1: one lumped torsional mode instead of the travelling waves
P_K = 21  # lumped: the string's stiffness G J / L
P_INV_IEQ = 22  # lumped: 1 / (I_B + I L / 3)
N_PARAMS = 23

# history ring rows (each of length N, slot k mod N holds step k)
H_Z = 0
H_B = 1
H_E = 2
H_OMEGA = 3
H_TOB = 4
H_ZDOT = 5
N_HIST = 6

# scalar state layout
S_K = 0
S_STUCK = 1
S_Y = 2
S_V = 3
S_SLOT = 4  # k mod the ring's length: the ring slot of step k
S_THETA = 5  # lumped: the string's twist phi_top - phi_bit
N_SCALARS = 6

# per-step outputs
O_Z = 0
O_TOB = 1
O_Y = 2
O_SURF_SPEED = 3
O_SURF_TORQUE = 4
O_OMEGA = 5
O_ZDOT = 6
O_STUCK = 7
N_OUT = 8


@njit(cache=True, error_model="numpy")
def sliding_torque(p: np.ndarray, z: float, direction: float) -> float:
    """T of (4)-(5) for a bit sliding in ``direction`` (+1 or -1)."""
    mu = p[P_MUC] + (p[P_MUS] - p[P_MUC]) * math.exp(-p[P_GV] * abs(z))
    return p[P_CB] * z + p[P_WR] * mu * direction


@njit(cache=True, error_model="numpy")
def _zdot(p: np.ndarray, z: float, b: float, e: float, direction: float) -> float:
    return p[P_PSI] * (2.0 * b - z) - sliding_torque(p, z, direction) * p[P_INV_IB] + e


@njit(cache=True, error_model="numpy")
def _rk4_piece(
    p: np.ndarray,
    z: float,
    b0: float,
    b1: float,
    e0: float,
    e1: float,
    s0: float,
    s1: float,
    direction: float,
) -> float:
    """Integrate the sliding bit over the step fractions [s0, s1], b and e linear in s."""
    h = p[P_H] * (s1 - s0)
    if h <= 0.0:
        return z
    sm = 0.5 * (s0 + s1)
    ba = b0 + (b1 - b0) * s0
    bm = b0 + (b1 - b0) * sm
    bb = b0 + (b1 - b0) * s1
    ea = e0 + (e1 - e0) * s0
    em = e0 + (e1 - e0) * sm
    eb = e0 + (e1 - e0) * s1
    k1 = _zdot(p, z, ba, ea, direction)
    k2 = _zdot(p, z + 0.5 * h * k1, bm, em, direction)
    k3 = _zdot(p, z + 0.5 * h * k2, bm, em, direction)
    k4 = _zdot(p, z + h * k3, bb, eb, direction)
    return z + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0


@njit(cache=True, error_model="numpy")
def _rk4_step(
    p: np.ndarray, z: float, k1: float, b0: float, b1: float, e0: float, e1: float, d: float
) -> float:
    """:func:`_rk4_piece` over the whole step, its first slope ``k1`` = z'(t_k) given (the
    last step's, on the same z, b and e: the same number, one Stribeck exponential less)."""
    h = p[P_H]
    bm = b0 + (b1 - b0) * 0.5  # as _rk4_piece forms them, rounding included
    em = e0 + (e1 - e0) * 0.5
    bb = b0 + (b1 - b0)
    eb = e0 + (e1 - e0)
    k2 = _zdot(p, z + 0.5 * h * k1, bm, em, d)
    k3 = _zdot(p, z + 0.5 * h * k2, bm, em, d)
    k4 = _zdot(p, z + h * k3, bb, eb, d)
    return z + h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0


@njit(cache=True, error_model="numpy")
def _from_rest(
    p: np.ndarray,
    s_rest: float,
    d0: float,
    d1: float,
    b0: float,
    b1: float,
    e0: float,
    e1: float,
) -> tuple[float, float]:
    """Bit at rest from fraction ``s_rest``: stay stuck, or break away and slide.

    Returns (z at the end of the step, stuck flag).
    """
    static = p[P_WR] * p[P_MUS]
    ds = d0 + (d1 - d0) * s_rest
    if abs(d1) <= static:
        return 0.0, 1.0
    direction = 1.0 if d1 > 0.0 else -1.0
    target = direction * static
    s_break = s_rest
    if abs(ds) <= static and d1 != ds:
        s_break = s_rest + (1.0 - s_rest) * (target - ds) / (d1 - ds)
        s_break = min(max(s_break, s_rest), 1.0)
    z = _rk4_piece(p, 0.0, b0, b1, e0, e1, s_break, 1.0, direction)
    if z * direction <= 0.0:
        return 0.0, 1.0
    return z, 0.0


@njit(cache=True, error_model="numpy")
def init_history(p: np.ndarray, hist: np.ndarray, scal: np.ndarray, omega0: float) -> None:
    """Both ends rotating rigidly at ``omega0`` until the bit engages at t = 0 (sec. 5).

    Before engagement the bit is off bottom (no torque), the string is untwisted and each
    travelling wave carries half the speed.  Step 0 is the instant of engagement.
    """
    n = hist.shape[1]
    for j in range(n):
        hist[H_Z, j] = omega0
        hist[H_B, j] = 0.5 * omega0
        hist[H_E, j] = 0.0
        hist[H_OMEGA, j] = omega0
        hist[H_TOB, j] = 0.0
        hist[H_ZDOT, j] = 0.0
    scal[S_K] = 0.0
    scal[S_SLOT] = 0.0
    scal[S_Y] = -p[P_C0] * p[P_ROP] / p[P_K0]
    scal[S_V] = 0.0
    drive = 2.0 * p[P_Z] * hist[H_B, 0]
    if omega0 == 0.0:
        static = p[P_WR] * p[P_MUS]
        scal[S_STUCK] = 1.0
        hist[H_TOB, 0] = min(max(drive, -static), static)
        hist[H_ZDOT, 0] = 0.0
    else:
        direction = 1.0 if omega0 > 0.0 else -1.0
        scal[S_STUCK] = 0.0
        hist[H_TOB, 0] = sliding_torque(p, omega0, direction)
        hist[H_ZDOT, 0] = _zdot(p, omega0, hist[H_B, 0], 0.0, direction)
    scal[S_THETA] = 0.0
    if p[P_LUMPED] > 0.5:  # untwisted: no torque reaches the bit before it engages
        for j in range(n):
            hist[H_B, j] = 0.0
        if omega0 == 0.0:
            hist[H_TOB, 0] = 0.0
        else:
            hist[H_ZDOT, 0] = -hist[H_TOB, 0] * p[P_INV_IEQ]


@njit(cache=True, error_model="numpy")
def _axial_accel(p: np.ndarray, y: float, v: float, force: float) -> float:
    return (force - p[P_C0] * (v + p[P_ROP]) - p[P_K0] * y) / p[P_M0]


@njit(cache=True, error_model="numpy")
def _axial_step(p: np.ndarray, y: float, v: float, f0: float, f1: float) -> tuple[float, float]:
    """RK4 step of (9), m0 y'' + c0 (y' + ROP) + k0 y = f, f linear over the step."""
    h = p[P_H]
    fm = 0.5 * (f0 + f1)
    k1y, k1v = v, _axial_accel(p, y, v, f0)
    k2y = v + 0.5 * h * k1v
    k2v = _axial_accel(p, y + 0.5 * h * k1y, v + 0.5 * h * k1v, fm)
    k3y = v + 0.5 * h * k2v
    k3v = _axial_accel(p, y + 0.5 * h * k2y, v + 0.5 * h * k2v, fm)
    k4y = v + h * k3v
    k4v = _axial_accel(p, y + h * k3y, v + h * k3v, f1)
    y1 = y + h * (k1y + 2.0 * k2y + 2.0 * k3y + k4y) / 6.0
    v1 = v + h * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0
    return y1, v1


@njit(cache=True, error_model="numpy")
def _wrapped(slot: int, ring: int) -> int:
    """``slot`` modulo ``ring`` for a slot less than one ring away from [0, ring)."""
    if slot >= ring:
        return slot - ring
    if slot < 0:
        return slot + ring
    return slot


@njit(cache=True, error_model="numpy")
def _lumped_rates(
    p: np.ndarray, theta: float, z: float, omega: float, e: float, direction: float, stuck: bool
) -> tuple[float, float]:
    """(theta', z') of the lumped mode; a stuck bit has z = z' = 0."""
    spring = p[P_K] * theta
    dtheta = omega - spring / p[P_CA] - z
    if stuck:
        return dtheta, 0.0
    return dtheta, (spring - sliding_torque(p, z, direction)) * p[P_INV_IEQ] + e


@njit(cache=True, error_model="numpy")
def _lumped_piece(
    p: np.ndarray,
    theta: float,
    z: float,
    w0: float,
    w1: float,
    e0: float,
    e1: float,
    s0: float,
    s1: float,
    direction: float,
    stuck: bool,
) -> tuple[float, float]:
    """RK4 of the lumped mode over the step fractions [s0, s1], Omega and e linear in s."""
    h = p[P_H] * (s1 - s0)
    if h <= 0.0:
        return theta, z
    sm = 0.5 * (s0 + s1)
    wa, wm, wb = w0 + (w1 - w0) * s0, w0 + (w1 - w0) * sm, w0 + (w1 - w0) * s1
    ea, em, eb = e0 + (e1 - e0) * s0, e0 + (e1 - e0) * sm, e0 + (e1 - e0) * s1
    a1, b1 = _lumped_rates(p, theta, z, wa, ea, direction, stuck)
    a2, b2 = _lumped_rates(p, theta + 0.5 * h * a1, z + 0.5 * h * b1, wm, em, direction, stuck)
    a3, b3 = _lumped_rates(p, theta + 0.5 * h * a2, z + 0.5 * h * b2, wm, em, direction, stuck)
    a4, b4 = _lumped_rates(p, theta + h * a3, z + h * b3, wb, eb, direction, stuck)
    theta1 = theta + h * (a1 + 2.0 * a2 + 2.0 * a3 + a4) / 6.0
    z1 = z + h * (b1 + 2.0 * b2 + 2.0 * b3 + b4) / 6.0
    return theta1, z1


@njit(cache=True, error_model="numpy")
def _lumped_from_rest(
    p: np.ndarray, theta: float, s_rest: float, w0: float, w1: float, e0: float, e1: float
) -> tuple[float, float, float]:
    """The bit at rest from fraction ``s_rest``: (theta, z, stuck) at the step's end; it
    breaks away at the interpolated instant the spring's torque crosses static friction."""
    static = p[P_WR] * p[P_MUS]
    held, _ = _lumped_piece(p, theta, 0.0, w0, w1, e0, e1, s_rest, 1.0, 1.0, True)
    if abs(p[P_K] * held) <= static:
        return held, 0.0, 1.0
    direction = 1.0 if held > 0.0 else -1.0
    before, after = p[P_K] * theta, p[P_K] * held
    s_break = s_rest
    if abs(before) <= static and after != before:
        s_break = s_rest + (1.0 - s_rest) * (direction * static - before) / (after - before)
        s_break = min(max(s_break, s_rest), 1.0)
    at_break = (
        theta + (held - theta) * (s_break - s_rest) / (1.0 - s_rest) if s_rest < 1.0 else held
    )
    theta1, z1 = _lumped_piece(p, at_break, 0.0, w0, w1, e0, e1, s_break, 1.0, direction, False)
    if z1 * direction <= 0.0:
        return held, 0.0, 1.0
    return theta1, z1, 0.0


@njit(cache=True, error_model="numpy")
def _advance_lumped(
    p: np.ndarray,
    hist: np.ndarray,
    scal: np.ndarray,
    omega_next: float,
    disturbance_next: float,
    out: np.ndarray,
) -> None:
    """:func:`advance` for the lumped mode of the module's docstring."""
    ring = hist.shape[1]
    n = int(p[P_N])
    cur = int(scal[S_SLOT])
    nxt = _wrapped(cur + 1, ring)
    past_n1 = _wrapped(nxt - n, ring)
    past_n0 = _wrapped(cur - n, ring)
    static = p[P_WR] * p[P_MUS]
    w0, w1 = hist[H_OMEGA, cur], omega_next
    e0, e1 = hist[H_E, cur], disturbance_next
    theta0, z0 = scal[S_THETA], hist[H_Z, cur]
    if scal[S_STUCK] > 0.5:
        theta1, z1, stuck = _lumped_from_rest(p, theta0, 0.0, w0, w1, e0, e1)
    else:
        direction = 1.0 if z0 > 0.0 else -1.0
        theta1, z1 = _lumped_piece(p, theta0, z0, w0, w1, e0, e1, 0.0, 1.0, direction, False)
        stuck = 0.0
        if z1 * direction <= 0.0:
            s_cross = z0 / (z0 - z1) if z0 != z1 else 1.0
            theta_c, _ = _lumped_piece(
                p, theta0, z0, w0, w1, e0, e1, 0.0, s_cross, direction, False
            )
            if abs(p[P_K] * theta_c) <= static:
                theta1, z1, stuck = _lumped_from_rest(p, theta_c, s_cross, w0, w1, e0, e1)
            else:
                reverse = 1.0 if theta_c > 0.0 else -1.0
                theta1, z1 = _lumped_piece(
                    p, theta_c, 0.0, w0, w1, e0, e1, s_cross, 1.0, reverse, False
                )
                if z1 * reverse <= 0.0:
                    z1, stuck = 0.0, 1.0
    spring = p[P_K] * theta1
    if stuck > 0.5:
        z1 = 0.0
        tob1 = min(max(spring, -static), static)
        zdot1 = 0.0
    else:
        direction1 = 1.0 if z1 > 0.0 else -1.0
        tob1 = sliding_torque(p, z1, direction1)
        zdot1 = (spring - tob1) * p[P_INV_IEQ] + e1
    f0 = -p[P_MU1] * (hist[H_TOB, cur] - hist[H_TOB, past_n0])
    f1 = -p[P_MU1] * (tob1 - hist[H_TOB, past_n1])
    y1, v1 = _axial_step(p, scal[S_Y], scal[S_V], f0, f1)
    hist[H_Z, nxt] = z1
    hist[H_B, nxt] = 0.0
    hist[H_E, nxt] = e1
    hist[H_OMEGA, nxt] = w1
    hist[H_TOB, nxt] = tob1
    hist[H_ZDOT, nxt] = zdot1
    scal[S_K] = scal[S_K] + 1
    scal[S_SLOT] = nxt
    scal[S_STUCK] = stuck
    scal[S_Y] = y1
    scal[S_V] = v1
    scal[S_THETA] = theta1
    out[O_Z] = z1
    out[O_TOB] = tob1
    out[O_Y] = y1
    out[O_SURF_SPEED] = w1 - spring / p[P_CA]
    out[O_SURF_TORQUE] = spring
    out[O_OMEGA] = w1
    out[O_ZDOT] = zdot1
    out[O_STUCK] = stuck


@njit(cache=True, error_model="numpy", inline="always")
def advance(
    p: np.ndarray,
    hist: np.ndarray,
    scal: np.ndarray,
    omega_next: float,
    disturbance_next: float,
    out: np.ndarray,
) -> None:
    """Advance one step h from t_k to t_{k+1}; write the outputs at t_{k+1} into ``out``.

    ``omega_next`` is the top-drive speed at t_{k+1} (it reaches the bit tau later) and
    ``disturbance_next`` the additive omega of (3) at t_{k+1}.  The ring ``hist`` has
    N + 2 slots so that every value from t_{k-N} to t_{k+1} is held at once.
    """
    if p[P_LUMPED] > 0.5:
        _advance_lumped(p, hist, scal, omega_next, disturbance_next, out)
        return
    ring = hist.shape[1]
    n = int(p[P_N])
    m = int(p[P_M])
    k = int(scal[S_K])
    cur = int(scal[S_SLOT])
    nxt = _wrapped(cur + 1, ring)
    past_n1 = _wrapped(nxt - n, ring)  # t_{k+1} - 2 tau
    past_n0 = _wrapped(cur - n, ring)  # t_k - 2 tau
    back = _wrapped(nxt - m, ring)  # t_{k+1} - tau
    ups = p[P_UPS]
    ib = p[P_IB]
    zimp = p[P_Z]
    static = p[P_WR] * p[P_MUS]

    z0 = hist[H_Z, cur]
    b0 = hist[H_B, cur]
    e0 = hist[H_E, cur]
    b1 = -ups * hist[H_Z, past_n1] + ups * hist[H_B, past_n1] + p[P_CTOP] * hist[H_OMEGA, back]
    e1 = disturbance_next + ups * hist[H_E, past_n1]
    d0 = 2.0 * zimp * b0 + ib * e0
    d1 = 2.0 * zimp * b1 + ib * e1

    if scal[S_STUCK] > 0.5:
        z1, stuck = _from_rest(p, 0.0, d0, d1, b0, b1, e0, e1)
    else:
        direction = 1.0 if z0 > 0.0 else -1.0
        z1 = _rk4_step(p, z0, hist[H_ZDOT, cur], b0, b1, e0, e1, direction)
        stuck = 0.0
        if z1 * direction <= 0.0:
            s_cross = z0 / (z0 - z1) if z0 != z1 else 1.0
            d_cross = d0 + (d1 - d0) * s_cross
            if abs(d_cross) <= static:
                z1, stuck = _from_rest(p, s_cross, d0, d1, b0, b1, e0, e1)
            else:
                reverse = 1.0 if d_cross > 0.0 else -1.0
                z1 = _rk4_piece(p, 0.0, b0, b1, e0, e1, s_cross, 1.0, reverse)
                if z1 * reverse <= 0.0:
                    z1, stuck = 0.0, 1.0

    if stuck > 0.5:
        tob1 = min(max(d1, -static), static)
        zdot1 = 0.0
    else:
        direction1 = 1.0 if z1 > 0.0 else -1.0
        tob1 = sliding_torque(p, z1, direction1)
        zdot1 = _zdot(p, z1, b1, e1, direction1)

    f0 = -p[P_MU1] * (hist[H_TOB, cur] - hist[H_TOB, past_n0])
    f1 = -p[P_MU1] * (tob1 - hist[H_TOB, past_n1])
    y1, v1 = _axial_step(p, scal[S_Y], scal[S_V], f0, f1)

    hist[H_Z, nxt] = z1
    hist[H_B, nxt] = b1
    hist[H_E, nxt] = e1
    hist[H_OMEGA, nxt] = omega_next
    hist[H_TOB, nxt] = tob1
    hist[H_ZDOT, nxt] = zdot1
    scal[S_K] = k + 1
    scal[S_SLOT] = nxt
    scal[S_STUCK] = stuck
    scal[S_Y] = y1
    scal[S_V] = v1

    # surface: the upgoing wave at the top is phi'(t) = z(t - tau) - b(t - tau)
    phi_top = hist[H_Z, back] - hist[H_B, back]
    surface_speed = (1.0 - ups) * phi_top + p[P_CTOP] * omega_next
    out[O_Z] = z1
    out[O_TOB] = tob1
    out[O_Y] = y1
    out[O_SURF_SPEED] = surface_speed
    out[O_SURF_TORQUE] = p[P_CA] * (omega_next - surface_speed)
    out[O_OMEGA] = omega_next
    out[O_ZDOT] = zdot1
    out[O_STUCK] = stuck


@njit(cache=True, error_model="numpy", nogil=True)
def run_open_loop(
    p: np.ndarray,
    hist: np.ndarray,
    scal: np.ndarray,
    omega: np.ndarray,
    disturbance: np.ndarray,
    out: np.ndarray,
) -> None:
    """Advance ``len(omega)`` steps with a prescribed top-drive speed; ``out`` is (steps, N_OUT)."""
    row = np.empty(N_OUT)
    for i in range(omega.shape[0]):
        advance(p, hist, scal, omega[i], disturbance[i], row)
        for j in range(N_OUT):
            out[i, j] = row[j]
