"""The matrix Phi of Theorem 2, derived term by term from (23)-(25); numpy or cvxpy alike.

eta = (x, x_d, x', x'_d, u, f, f_d, omega) with x_d = x(t - 2tau), u = u(t - tau).  Phi is
the sum of

* the bound (23) on dV/dt + sigma V:  2 x^T P x' + sigma x^T P x + x^T S x
  - e^{-2 sigma tau} x_d^T S x_d - e^{-2 sigma tau} (x - x_d)^T R (x - x_d) + 4 tau^2 x'^T R x';
* the first null term of (24): 2 [P2 x + P3 x' + P4 x'_d + P5 u + P6 f + P7 f_d + P8 omega]^T
  [-x' - D x'_d + A0 x + A1 x_d + B u + C0 f + C1 f_d + omega];
* the second null term of (24): 2 [P9 u + P10 x'_d + P11 x_d]^T [-u + K0 x'_d + K1 x_d];
* the perturbation term (25): -beta omega^T K_omega omega (the +beta goes to the right);
* the S-procedure terms missing from the printed theorem, for |f| <= f_bound:
  -beta_f f^T f / f_bound^2 and -beta_fd f_d^T f_d / f_bound^2 (+beta_f + beta_fd to the right).

Readings of the printed (21) that this derivation settles: B_1 is B (there is one input
matrix); P_1^T K_1 in Phi_22 is P11^T K1; in row 2 the entries are A1^T P3, A1^T P6,
A1^T P7, A1^T P8 (the print shifts P6..P8 one column); the first multiplier of (24)
multiplies x(t), not x'(t) (Phi_11 holds P2^T A0 + A0^T P2).

Two obstructions make the printed theorem infeasible for every choice of gains and
multipliers, because the null terms vanish on any eta consistent with (18) and (20):

* eta = (0, 0, C0 f, 0, 0, f, 0, 0) gives eta^T Phi eta = 4 tau^2 f^T C0^T R C0 f > 0
  when C0 != 0: the bound on f is never used.  Fixed by the S-procedure terms above.
* eta = (0, 0, (B K0 - D) v, v, K0 v, 0, 0, 0) gives 4 tau^2 v^T (BK0-D)^T R (BK0-D) v >= 0:
  the functional (22) has no term in x', so nothing penalises x'(t - 2tau), the
  neutral direction.  Fixed by adding the standard neutral term of Fridman (2001),
  int_{t-2tau}^t e^{sigma(s-t)} x'^T(s) Q x'(s) ds, to (22): it adds x'^T Q x' -
  e^{-2 sigma tau} x'_d^T Q x'_d to (23) and 2 tau lambda_max(Q) to alpha2.  It can
  only hold when the closed-loop difference operator D - B K0 is Schur stable with
  margin e^{-sigma tau}, which is the strong stability the loop needs anyway.

A certificate without ``Q`` is read as the printed functional (22).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hil.certify.synthesis.certificate import Certificate, LinearModel

BLOCKS = ("x", "xd", "xdot", "xdotd", "u", "f", "fd", "w")
REDUCED_BLOCKS = tuple(b for b in BLOCKS if b != "u")

Terms = list[tuple[str, str, Any]]


def block_sizes(model: LinearModel) -> dict[str, int]:
    n, m, q = model.n, model.m, model.q
    return {"x": n, "xd": n, "xdot": n, "xdotd": n, "u": m, "f": q, "fd": q, "w": n}


def phi_terms(
    model: LinearModel,
    K0: Any,
    K1: Any,
    mult: dict[str, Any],
    sigma: float,
    omega_bound: float,
    with_f_bounds: bool,
    substitute_law: bool = False,
) -> Terms:
    """Contributions (row block, column block, matrix) whose sum is Phi.

    Works for numpy arrays and for cvxpy expressions (only ``@``, ``.T``, ``+`` and
    scalar products are used).  With ``substitute_law`` the input is eliminated,
    u(t - tau) = K0 x'_d + K1 x_d, in the first null term; the second null term and the
    u block (P5, P9..P11) drop out and Phi lives on ``REDUCED_BLOCKS``.  That is Phi
    restricted to the kernel of the second null term's right factor: by Finsler's lemma
    the full Phi with P9 = rho I, P10 = -rho K0, P11 = -rho K1, P5 = 0 is negative
    definite for rho large enough exactly when this one is.
    """
    n, m = model.n, model.m
    I_n, I_m = np.eye(n), np.eye(m)
    decay = math.exp(-2.0 * sigma * model.tau)
    P, S, R = mult["P"], mult["S"], mult["R"]
    terms: Terms = []

    def cross(i: str, j: str, M: Any) -> None:
        """2 eta_i^T M eta_j."""
        terms.append((i, j, M))
        terms.append((j, i, M.T))

    def quad(i: str, M: Any) -> None:
        """eta_i^T M eta_i with M symmetric."""
        terms.append((i, i, M))

    # (23)
    cross("x", "xdot", P)
    quad("x", sigma * P + S - decay * R)
    quad("xd", -decay * (S + R))
    cross("x", "xd", decay * R)
    quad("xdot", 4.0 * model.tau**2 * R)
    if "Q" in mult:
        Q = mult["Q"]
        quad("xdot", Q)
        quad("xdotd", -decay * Q)
    # (24), first null term
    left = {
        "x": mult["P2"],
        "xdot": mult["P3"],
        "xdotd": mult["P4"],
        "f": mult["P6"],
        "fd": mult["P7"],
        "w": mult["P8"],
    }
    right = {
        "xdot": -I_n,
        "xdotd": -model.D,
        "x": model.A0,
        "xd": model.A1,
        "u": model.B,
        "f": model.C0,
        "fd": model.C1,
        "w": I_n,
    }
    if substitute_law:
        del right["u"]
        right["xdotd"] = -model.D + model.B @ K0
        right["xd"] = model.A1 + model.B @ K1
    else:
        left["u"] = mult["P5"]
    for i, Mi in left.items():
        for j, Nj in right.items():
            cross(i, j, Mi.T @ Nj)
    if substitute_law:
        _add_perturbation_terms(quad, model, mult, omega_bound, with_f_bounds)
        return terms
    # (24), second null term
    left2 = {"u": mult["P9"], "xdotd": mult["P10"], "xd": mult["P11"]}
    right2 = {"u": -I_m, "xdotd": K0, "xd": K1}
    for i, Mi in left2.items():
        for j, Nj in right2.items():
            cross(i, j, Mi.T @ Nj)
    _add_perturbation_terms(quad, model, mult, omega_bound, with_f_bounds)
    return terms


def _add_perturbation_terms(
    quad: Callable[[str, Any], None],
    model: LinearModel,
    mult: dict[str, Any],
    omega_bound: float,
    with_f_bounds: bool,
) -> None:
    """(25) for omega, and the S-procedure terms for |f| <= f_bound."""
    quad("w", -(mult["beta"] / omega_bound) * np.eye(model.n))
    if with_f_bounds:
        assert model.f_bound is not None
        scale = 1.0 / model.f_bound**2
        I_q = np.eye(model.q)
        quad("f", -(mult["beta_f"] * scale) * I_q)
        quad("fd", -(mult["beta_fd"] * scale) * I_q)


def assemble(
    terms: Terms,
    sizes: dict[str, int],
    zeros: Callable[[int, int], Any],
    bmat: Callable[[list[list[Any]]], Any],
    blocks: tuple[str, ...] = BLOCKS,
) -> Any:
    """Sum the contributions into the block matrix over ``blocks``."""
    grid: dict[tuple[str, str], Any] = {}
    for i, j, M in terms:
        grid[(i, j)] = M if (i, j) not in grid else grid[(i, j)] + M
    rows = [[grid.get((i, j), zeros(sizes[i], sizes[j])) for j in blocks] for i in blocks]
    return bmat(rows)


def phi_matrix(cert: Certificate) -> np.ndarray:
    """Phi of a certificate in float64, symmetrised against rounding."""
    mult: dict[str, Any] = dict(cert.multipliers)
    mult["beta"] = cert.beta
    if not cert.printed_theorem:
        mult["beta_f"] = cert.beta_f
        mult["beta_fd"] = cert.beta_fd
    terms = phi_terms(
        cert.model,
        cert.K0,
        cert.K1,
        mult,
        cert.sigma,
        cert.omega_bound,
        with_f_bounds=not cert.printed_theorem,
    )
    phi = assemble(terms, block_sizes(cert.model), lambda r, c: np.zeros((r, c)), np.block)
    return 0.5 * (phi + phi.T)
