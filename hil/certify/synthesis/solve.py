"""Gain synthesis for Theorem 2 (with the S-procedure on f) in cvxpy/Clarabel.  Offline only.

Phi is bilinear in the gains and P9..P11.  Those multipliers only enforce the law
u = K0 x'_d + K1 x_d, and the best of them lie at infinity (a larger P9 always helps),
so no solver can return the optimum of (21) as printed.  The LMI solved here has the law
substituted (``phi_terms(substitute_law=True)``): for fixed gains it is an LMI in
(P, S, R, P2, P3, P4, P6, P7, P8, beta, beta_f, beta_fd) with the gains as cvxpy
parameters (compiled once, re-solved per gain).  The full certificate is then rebuilt
with P5 = 0, P9 = rho I, P10 = -rho K0, P11 = -rho K1 and rho doubled until the full
Phi verifies (Finsler's lemma says such a rho exists).  The gains come from an outer
Nelder-Mead search with one LMI per evaluation.

Scaling: the LMI is solved for x / s and f / f_bound, with s the state deviation the
bounded friction can drive (``LinearModel.natural_state_scale``), so that every block
of Phi is of order one; the normalisation P >= I fixes the homogeneity of Phi in the
multipliers, and the minimum of beta + beta_f + beta_fd is then the ultimate bound
times sigma (in scaled units).  Every certificate is mapped back (the n- and m-sized
multipliers divided by s^2, P6 and P7 by s f_bound, the betas unchanged: the quadratic
form is the same) and re-checked by :mod:`verify` in float64.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
from scipy.optimize import minimize

from hil.certify.synthesis.bounds import certificate_bounds
from hil.certify.synthesis.certificate import MATRIX_MULTIPLIERS, Certificate, LinearModel
from hil.certify.synthesis.phi import REDUCED_BLOCKS, assemble, block_sizes, phi_terms
from hil.certify.synthesis.verify import verify_certificate

PHI_MARGIN = 1e-3  # Phi(scaled) <= -PHI_MARGIN I
DEFINITE_MARGIN = 1e-6  # S, R >= DEFINITE_MARGIN I
SOLVER = "CLARABEL"
RHO_DOUBLINGS = 40


class SynthesisError(RuntimeError):
    """The solver failed or no certificate was found; never a feasible result."""


@dataclass(frozen=True)
class SynthesisResult:
    certificate: Certificate
    ultimate_bound: float
    solve_time_s: float
    lmi_solves: int


class GainLmi:
    """The LMI of Theorem 2 at fixed sigma, with the gains as parameters."""

    def __init__(self, model: LinearModel, sigma: float, omega_bound: float):
        if model.f_bound is None:
            raise SynthesisError("the model needs f_bound: the printed theorem is infeasible")
        self.model = model
        self.state_scale = model.natural_state_scale()
        self.scaled = model.rescaled(self.state_scale)
        self.sigma = sigma
        self.omega_bound = omega_bound
        n, m, q = model.n, model.m, model.q
        self.K0 = cp.Parameter((m, n))
        self.K1 = cp.Parameter((m, n))
        shapes = {
            "P2": (n, n),
            "P3": (n, n),
            "P4": (n, n),
            "P6": (n, q),
            "P7": (n, q),
            "P8": (n, n),
        }
        v: dict[str, Any] = {k: cp.Variable(s, name=k) for k, s in shapes.items()}
        for k in ("P", "S", "R", "Q"):
            v[k] = cp.Variable((n, n), symmetric=True, name=k)
        for k in ("beta", "beta_f", "beta_fd"):
            v[k] = cp.Variable(name=k)
        self.vars = v
        scaled_omega_bound = omega_bound / self.state_scale**2
        terms = phi_terms(
            self.scaled,
            self.K0,
            self.K1,
            v,
            sigma,
            scaled_omega_bound,
            with_f_bounds=True,
            substitute_law=True,
        )
        phi = assemble(
            terms,
            block_sizes(self.scaled),
            lambda r, c: np.zeros((r, c)),
            cp.bmat,
            REDUCED_BLOCKS,
        )
        size = phi.shape[0]
        sym_phi = 0.5 * (phi + phi.T)
        constraints = [
            sym_phi << -PHI_MARGIN * np.eye(size),
            v["P"] >> np.eye(n),
            v["S"] >> DEFINITE_MARGIN * np.eye(n),
            v["R"] >> DEFINITE_MARGIN * np.eye(n),
            v["Q"] >> 0,
            v["beta"] >= DEFINITE_MARGIN,
            v["beta_f"] >= 0,
            v["beta_fd"] >= 0,
        ]
        self.objective = v["beta"] + v["beta_f"] + v["beta_fd"]
        self.problem = cp.Problem(cp.Minimize(self.objective), constraints)
        self.solves = 0

    def solve(self, K0: np.ndarray, K1: np.ndarray) -> Certificate | None:
        """A verified certificate for these gains, or None when the LMI has none."""
        self.K0.value = np.atleast_2d(K0)
        self.K1.value = np.atleast_2d(K1)
        self.solves += 1
        try:
            with warnings.catch_warnings():
                # inaccurate solves are re-checked below; the warning adds nothing
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=SOLVER)
        except cp.error.SolverError:
            return None
        # an inaccurate optimum is still a candidate: verify() in float64 is the judge
        if self.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return None
        return self._full_certificate()

    def _full_certificate(self) -> Certificate | None:
        """Map the reduced solution back to (21)'s multipliers and find rho, or None."""
        v = self.vars
        f_bound = self.model.f_bound
        assert f_bound is not None
        n, m = self.model.n, self.model.m
        s2 = self.state_scale**2
        K0 = np.array(self.K0.value, dtype=float)
        K1 = np.array(self.K1.value, dtype=float)
        mult = {
            k: np.atleast_2d(np.array(v[k].value, dtype=float)) / s2
            for k in v
            if k not in ("beta", "beta_f", "beta_fd")
        }
        for k in ("P", "S", "R", "Q"):
            mult[k] = 0.5 * (mult[k] + mult[k].T)
        mult["P6"] = mult["P6"] * s2 / (self.state_scale * f_bound)
        mult["P7"] = mult["P7"] * s2 / (self.state_scale * f_bound)
        mult["P5"] = np.zeros((n, m))
        rho = float(np.max(np.abs(mult["P2"]))) + 1.0
        for _ in range(RHO_DOUBLINGS):
            mult["P9"] = rho * np.eye(m)
            mult["P10"] = -rho * K0
            mult["P11"] = -rho * K1
            cert = self._certificate_with(dict(mult), K0, K1)
            if verify_certificate(cert)["feasible"]:
                return cert
            rho *= 4.0
        return None

    def _certificate_with(
        self, mult: dict[str, np.ndarray], K0: np.ndarray, K1: np.ndarray
    ) -> Certificate:
        v = self.vars
        return Certificate(
            sigma=self.sigma,
            omega_bound=self.omega_bound,
            model=self.model,
            K0=K0,
            K1=K1,
            multipliers={k: mult[k] for k in (*MATRIX_MULTIPLIERS, "Q")},
            beta=float(v["beta"].value),
            beta_f=max(0.0, float(v["beta_f"].value)),
            beta_fd=max(0.0, float(v["beta_fd"].value)),
        )


def strong_stability_sum(model: LinearModel, K0: np.ndarray) -> float:
    """||D|| + ||B K0||: below 1 the difference operator is stable for any delays."""
    return float(np.linalg.norm(model.D, 2) + np.linalg.norm(model.B @ K0, 2))


def certify_gains(
    model: LinearModel, K0: np.ndarray, K1: np.ndarray, sigma: float, omega_bound: float
) -> SynthesisResult:
    """The best certificate (smallest ultimate bound) for given gains."""
    start = time.perf_counter()
    lmi = GainLmi(model, sigma, omega_bound)
    cert = lmi.solve(K0, K1)
    if cert is None:
        raise SynthesisError(
            f"no certificate for these gains at sigma = {sigma} "
            f"(solver status {lmi.problem.status})"
        )
    return SynthesisResult(
        cert, certificate_bounds(cert).ultimate_bound, time.perf_counter() - start, lmi.solves
    )


def synthesize_gains(
    model: LinearModel,
    sigma: float,
    omega_bound: float,
    start_K0: np.ndarray,
    start_K1: np.ndarray,
    max_evaluations: int = 120,
    strong_stability_margin: float | None = None,
) -> SynthesisResult:
    """Gains minimising the certified ultimate bound at ``sigma`` (outer Nelder-Mead).

    With ``strong_stability_margin`` the search keeps the closed-loop difference operator
    strongly stable, ||D|| + ||B K0|| <= 1 - margin, so that the loop survives a mismatch
    between the string's delay and the controller's (see :mod:`analysis`).
    """
    start = time.perf_counter()
    lmi = GainLmi(model, sigma, omega_bound)
    m, n = model.m, model.n
    best: dict[str, Any] = {"bound": math.inf, "cert": None}

    def evaluate(theta: np.ndarray) -> float:
        K0 = theta[: m * n].reshape(m, n)
        K1 = theta[m * n :].reshape(m, n)
        if strong_stability_margin is not None and (
            strong_stability_sum(model, K0) > 1.0 - strong_stability_margin
        ):
            return 1e12
        cert = lmi.solve(K0, K1)
        if cert is None:
            return 1e12
        bound = certificate_bounds(cert).ultimate_bound
        if bound < best["bound"]:
            best.update(bound=bound, cert=cert)
        return bound

    theta0 = np.concatenate([np.ravel(start_K0), np.ravel(start_K1)])
    evaluate(theta0)
    simplex_step = np.where(np.abs(theta0) > 1e-3, 0.15 * np.abs(theta0), 0.05)
    simplex = np.vstack(
        [theta0] + [theta0 + np.eye(theta0.size)[i] * simplex_step[i] for i in range(theta0.size)]
    )
    minimize(
        evaluate,
        theta0,
        method="Nelder-Mead",
        options={
            "maxfev": max_evaluations,
            "initial_simplex": simplex,
            "xatol": 1e-4,
            "fatol": 1e-6,
        },
    )
    if best["cert"] is None:
        raise SynthesisError(f"no certificate found at sigma = {sigma} from the given start")
    return SynthesisResult(best["cert"], best["bound"], time.perf_counter() - start, lmi.solves)


def largest_sigma(
    model: LinearModel,
    omega_bound: float,
    K0: np.ndarray,
    K1: np.ndarray,
    optimise_gains: bool,
    sigma_low: float = 0.05,
    sigma_high: float = 20.0,
    tolerance: float = 0.01,
) -> SynthesisResult:
    """Bisection for the largest sigma with a certificate (for these gains, or searched)."""
    start = time.perf_counter()
    solves = 0

    def attempt(sigma: float) -> Certificate | None:
        nonlocal solves
        try:
            if optimise_gains:
                result = synthesize_gains(model, sigma, omega_bound, K0, K1, max_evaluations=40)
            else:
                result = certify_gains(model, K0, K1, sigma, omega_bound)
        except SynthesisError:
            return None
        finally:
            solves += 1
        return result.certificate

    best = attempt(sigma_low)
    if best is None:
        raise SynthesisError(f"no certificate even at sigma = {sigma_low}")
    lo, hi = sigma_low, sigma_high
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        cert = attempt(mid)
        if cert is None:
            hi = mid
        else:
            lo, best = mid, cert
    return SynthesisResult(
        best, certificate_bounds(best).ultimate_bound, time.perf_counter() - start, solves
    )
