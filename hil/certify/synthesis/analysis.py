"""Linear analysis of the closed loop (18)+(20) about its operating point (scalar case).

With f linearised as f ~ k_f x (k_f the slope of the friction term at the operating
point), a controller delay tau_c (the plant has tau) and an optional first-order filter
1/(1 + s T_f) on the derivative channel, the characteristic quasi-polynomial is::

    Delta(s) = (1 + s T_f) [s (1 + d e^{-2 tau s}) - a0' - a1' e^{-2 tau s}]
               - b e^{-(tau + tau_c) s} (K0 s + K1 (1 + s T_f)),
    a0' = a0 + c0 k_f,   a1' = a1 + c1 k_f.

Without the filter the principal part is s (1 + d e^{-2 tau s} - b K0 e^{-(tau + tau_c) s}):
a neutral system whose difference operator has the coefficient d - b K0 when the delays
match.  Strong stability in Hale's sense (stability that survives arbitrarily small
changes of the delays) needs |d| + |b K0| < 1, not only |d - b K0| < 1: the paper's
gains cancel the neutral term (|d - b K0| ~ 1e-4) but have |d| + |b K0| ~ 1.48, so any
mismatch between tau_c and tau opens a chain of roots in the right half-plane.  With the
filter the principal part is s^2 T_f (1 + d e^{-2 tau s}): the radius is |d|.

Roots are found by Newton's method from a grid of starting points over the rectangle
(Re in [re_min, re_max], 0 <= Im <= im_max); the spectral abscissa reported is that of
the roots found there, and the chain asymptote of the difference operator is reported
beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class LoopParameters:
    a0: float
    a1: float
    d: float
    b: float
    c0: float
    c1: float
    tau: float
    K0: float
    K1: float
    friction_slope: float = 0.0
    controller_tau: float | None = None
    derivative_filter_s: float = 0.0

    @property
    def tau_c(self) -> float:
        return self.tau if self.controller_tau is None else self.controller_tau


def characteristic(p: LoopParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Delta(s) and Delta'(s)."""
    a0 = p.a0 + p.c0 * p.friction_slope
    a1 = p.a1 + p.c1 * p.friction_slope
    tf, h2, hc = p.derivative_filter_s, 2.0 * p.tau, p.tau + p.tau_c
    e2 = np.exp(-h2 * s)
    ec = np.exp(-hc * s)
    inner = s * (1.0 + p.d * e2) - a0 - a1 * e2
    d_inner = 1.0 + p.d * e2 - h2 * p.d * s * e2 + h2 * a1 * e2
    law = p.K0 * s + p.K1 * (1.0 + s * tf)
    d_law = p.K0 + p.K1 * tf
    value = (1.0 + s * tf) * inner - p.b * ec * law
    deriv = tf * inner + (1.0 + s * tf) * d_inner - p.b * ec * (d_law - hc * law)
    return value, deriv


def find_roots(
    fn: Any,
    re_min: float = -8.0,
    re_max: float = 4.0,
    im_max: float = 400.0,
    grid: tuple[int, int] = (13, 800),
    iterations: int = 60,
) -> np.ndarray:
    """Distinct roots of ``fn`` (returning value and derivative) in the rectangle, by Newton."""
    re, im = np.meshgrid(np.linspace(re_min, re_max, grid[0]), np.linspace(0.0, im_max, grid[1]))
    s = (re + 1j * im).ravel()
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            value, deriv = fn(s)
            step = value / deriv
            s = s - np.where(np.isfinite(step), step, 0.0)
        value, _ = fn(s)
        ok = np.isfinite(s) & (np.abs(value) < 1e-8 * (1.0 + np.abs(s)))
    s = s[
        ok
        & (s.real >= re_min - 1.0)
        & (s.real <= re_max + 1.0)
        & (s.imag >= -1e-9)
        & (s.imag <= im_max * 1.05)
    ]
    roots: list[complex] = []
    for r in s[np.argsort(-s.real)]:
        if all(abs(r - q) > 1e-6 * (1.0 + abs(r)) for q in roots):
            roots.append(complex(r))
    return np.array(roots)


def difference_operator(p: LoopParameters) -> dict[str, Any]:
    """The neutral part: coefficients, matched radius and strong stability."""
    if p.derivative_filter_s > 0.0:
        return {
            "coefficients": [p.d],
            "matched_radius": abs(p.d),
            "strongly_stable": abs(p.d) < 1.0,
            "asymptote": _asymptote(abs(p.d), p.tau),
        }
    matched = p.d - p.b * p.K0
    sum_abs = abs(p.d) + abs(p.b * p.K0)
    mismatched = p.controller_tau is not None and not math.isclose(p.tau_c, p.tau)
    return {
        "coefficients": [p.d, -p.b * p.K0],
        "matched_radius": abs(matched),
        "sum_of_moduli": sum_abs,
        "strongly_stable": sum_abs < 1.0,
        "asymptote": _asymptote(sum_abs if mismatched else abs(matched), p.tau),
    }


def _asymptote(radius: float, tau: float) -> float:
    """Real part the high-frequency root chains approach: ln(radius) / (2 tau)."""
    return -math.inf if radius == 0.0 else math.log(radius) / (2.0 * tau)


def analyse(p: LoopParameters, im_max: float = 400.0) -> dict[str, Any]:
    roots = find_roots(lambda s: characteristic(p, s), im_max=im_max)
    rightmost = roots[:6]
    abscissa = float(rightmost[0].real) if roots.size else -math.inf
    return {
        "spectral_abscissa": abscissa,
        "stable": abscissa < 0.0,
        "rightmost_roots": [[float(r.real), float(r.imag)] for r in rightmost],
        "difference_operator": difference_operator(p),
    }
