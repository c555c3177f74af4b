"""Lemma 1 for a certificate: the constants of (11), the envelope (13) and the time t* of (14).

alpha1 = lambda_min(P).  For alpha2 the paper prints lambda_max(P) + 2 tau lambda_max(S)
+ 4 tau^2 lambda_max(R); integrating the double integral of (22) gives
h * h^2 / 2 = 4 tau^3 for the R term (h = 2 tau), so::

    alpha2 = lambda_max(P) + 2 tau lambda_max(S) + 4 tau^3 lambda_max(R).

The printed value is larger (safe) when tau < 1 s and smaller (unsafe) on longer strings;
``paper_alpha2`` reports it for comparison.  The neutral term Q of :mod:`phi` adds
2 tau lambda_max(Q), since ||phi||_h bounds x' on the initial interval as well.
With beta_total = beta + beta_f + beta_fd::

    ||x(t)||^2 <= e^{-sigma t} (alpha2/alpha1 ||phi||_h^2 - beta_total/(alpha1 sigma))
                  + beta_total / (alpha1 sigma)                                   (13)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.certify.synthesis.certificate import Certificate


@dataclass(frozen=True)
class Bounds:
    alpha1: float
    alpha2: float
    paper_alpha2: float
    sigma: float
    beta_total: float

    @property
    def alpha_ratio(self) -> float:
        return self.alpha2 / self.alpha1

    @property
    def ultimate_bound(self) -> float:
        """beta_total / (alpha1 sigma): the practical-stability radius mu of (17), squared norm."""
        return self.beta_total / (self.alpha1 * self.sigma)

    def envelope(self, t: np.ndarray | float, phi_norm: float) -> np.ndarray:
        """Right-hand side of (13) for an initial history of norm ||phi||_h."""
        decay = np.exp(-self.sigma * np.asarray(t, dtype=float))
        return decay * (self.alpha_ratio * phi_norm**2 - self.ultimate_bound) + self.ultimate_bound

    def t_star(self, mu: float, phi_norm: float) -> float:
        """t*(mu, phi) of (14): from then on ||x(t)||^2 <= mu.  Needs mu > ultimate bound."""
        if not mu > self.ultimate_bound:
            raise ValueError(
                f"mu must exceed the ultimate bound {self.ultimate_bound:.6g}, got {mu}"
            )
        beta, s = self.beta_total, self.sigma
        if phi_norm <= math.sqrt(beta / (self.alpha2 * s)):
            return 0.0
        num = self.alpha2 * s * phi_norm**2 - beta
        den = self.alpha1 * s * mu - beta
        return max(0.0, math.log(num / den) / s)


def certificate_bounds(cert: Certificate) -> Bounds:
    m = cert.multipliers
    lam_min_p = float(np.min(np.linalg.eigvalsh(m["P"])))
    lam_max = {k: float(np.max(np.linalg.eigvalsh(m[k]))) for k in ("P", "S", "R")}
    tau = cert.model.tau
    lam_q = float(np.max(np.linalg.eigvalsh(m["Q"]))) if "Q" in m else 0.0
    alpha2 = lam_max["P"] + 2 * tau * (lam_max["S"] + lam_q) + 4 * tau**3 * lam_max["R"]
    paper_alpha2 = lam_max["P"] + 2 * tau * (lam_max["S"] + lam_q) + 4 * tau**2 * lam_max["R"]
    return Bounds(lam_min_p, alpha2, paper_alpha2, cert.sigma, cert.beta_total)
