"""Check a certificate independently of any solver: float64 eigenvalues of Phi, P, S, R."""

from __future__ import annotations

from typing import Any

import numpy as np

from hil.certify.synthesis.bounds import certificate_bounds
from hil.certify.synthesis.certificate import Certificate
from hil.certify.synthesis.phi import phi_matrix

# Phi < 0 and P, S, R > 0 are accepted when the largest (smallest) eigenvalue clears zero
# by this share of the matrix's norm: a margin, not rounding noise.
RELATIVE_MARGIN = 1e-9


def jacobi_scaled(phi: np.ndarray) -> np.ndarray:
    """D Phi D with D = diag(|Phi_ii|^-1/2): a congruence, so definiteness is unchanged.

    Phi mixes units (f is in N m, x in rad/s), so its raw eigenvalues span many decades
    and the small ones sit below float64 rounding of the large ones; the scaled matrix
    has a unit diagonal and eigenvalues that float64 resolves.
    """
    diag = np.abs(np.diag(phi))
    scale = 1.0 / np.sqrt(np.where(diag > 0.0, diag, 1.0))
    return phi * scale[:, None] * scale[None, :]


def verify_certificate(cert: Certificate) -> dict[str, Any]:
    """The report printed by ``stickslip verify``."""
    phi = phi_matrix(cert)
    max_eig = float(np.linalg.eigvalsh(phi)[-1])
    eig_scaled = np.linalg.eigvalsh(jacobi_scaled(phi))
    max_eig_scaled = float(eig_scaled[-1])
    phi_scale = float(np.max(np.abs(eig_scaled)))
    definite = {}
    for key in ("P", "S", "R"):
        eig = np.linalg.eigvalsh(cert.multipliers[key])
        definite[key] = bool(eig[0] > RELATIVE_MARGIN * max(1.0, float(np.max(np.abs(eig)))))
    phi_negative = max_eig_scaled < -RELATIVE_MARGIN * phi_scale
    feasible = phi_negative and all(definite.values())
    report: dict[str, Any] = {
        "max_eigenvalue": max_eig,
        "max_eigenvalue_scaled": max_eig_scaled,
        "relative_margin": -max_eig_scaled / phi_scale if phi_scale > 0 else 0.0,
        "feasible": feasible,
        "phi_negative_definite": phi_negative,
        "positive_definite": definite,
        "printed_theorem": cert.printed_theorem,
        "sigma": cert.sigma,
    }
    if all(definite.values()):
        b = certificate_bounds(cert)
        report.update(
            alpha1=b.alpha1,
            alpha2=b.alpha2,
            alpha2_as_printed=b.paper_alpha2,
            alpha_ratio=b.alpha_ratio,
            ultimate_bound=b.ultimate_bound,
            beta_total=b.beta_total,
            t_star=(
                "t*(mu, phi) = 0 if ||phi||_h <= sqrt(beta_total/(alpha2 sigma)), else "
                "(1/sigma) ln((alpha2 sigma ||phi||_h^2 - beta_total) / "
                "(alpha1 sigma mu - beta_total)), for mu > ultimate_bound"
            ),
            t_star_threshold=float(np.sqrt(b.beta_total / (b.alpha2 * b.sigma))),
        )
    if not feasible:
        report["verdict"] = "not a certificate: " + (
            "Phi is not negative definite"
            if not phi_negative
            else "P, S or R is not positive definite"
        )
    else:
        report["verdict"] = "certificate holds"
    return report
