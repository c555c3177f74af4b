"""The synthesis subcommands: verify, synthesize, envelope, analyze (offline tools).

They glue :mod:`hil.certify.synthesis` to a well: a certificate without ``model`` takes
the synthesis model of the well (:mod:`hil.certify.design_model`).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from hil.certify.design_model import synthesis_model
from hil.certify.envelope import check_envelope, closed_loop_equilibrium
from hil.certify.synthesis.analysis import LoopParameters, analyse
from hil.certify.synthesis.bounds import certificate_bounds
from hil.certify.synthesis.certificate import Certificate, CertificateError, parse_certificate
from hil.certify.synthesis.verify import verify_certificate
from rigkit.well import Well

MISMATCH = 0.05


def load_certificate(path: Path, well: Well) -> Certificate:
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise CertificateError(f"{path}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise CertificateError(f"{path}: not valid JSON: {exc}") from None
    return parse_certificate(data, synthesis_model(well))


def run_verify(cert: Certificate, mu: float | None, phi_norm: float | None) -> dict[str, Any]:
    report = verify_certificate(cert)
    if mu is not None and phi_norm is not None and "alpha1" in report:
        report["t_star_value"] = certificate_bounds(cert).t_star(mu, phi_norm)
        report["t_star_at"] = {"mu": mu, "phi_norm": phi_norm}
    return report


ROBUST_START_K0 = -0.035
STRONG_STABILITY_MARGIN = 0.02


def run_synthesize(
    well: Well,
    sigma: float,
    omega_bound: float,
    objective: str,
    out: Path,
    strongly_stable: bool = False,
    fixed_gains: tuple[float, float] | None = None,
) -> dict[str, Any]:
    from controller.laws.paper import PAPER_K0, PAPER_K1
    from hil.certify.synthesis.solve import (
        certify_gains,
        largest_sigma,
        strong_stability_sum,
        synthesize_gains,
    )

    model = synthesis_model(well)
    start_k0, start_k1 = np.array([[PAPER_K0]]), np.array([[PAPER_K1]])
    margin = None
    if strongly_stable:
        start_k0, margin = np.array([[ROBUST_START_K0]]), STRONG_STABILITY_MARGIN
    t0 = time.perf_counter()
    if fixed_gains is not None:
        result = certify_gains(
            model, np.array([[fixed_gains[0]]]), np.array([[fixed_gains[1]]]), sigma, omega_bound
        )
    elif objective == "bound":
        result = synthesize_gains(
            model, sigma, omega_bound, start_k0, start_k1, strong_stability_margin=margin
        )
    else:
        result = largest_sigma(
            model, omega_bound, start_k0, start_k1, optimise_gains=True, sigma_low=sigma
        )
    elapsed = time.perf_counter() - t0
    cert = result.certificate
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(cert.as_json(), indent=2) + "\n")
    report = verify_certificate(cert)
    return {
        "out": str(out),
        "objective": objective,
        "sigma": cert.sigma,
        "gains": {"K0": cert.K0.tolist(), "K1": cert.K1.tolist()},
        "ultimate_bound": result.ultimate_bound,
        "feasible": report["feasible"],
        "max_eigenvalue_scaled": report["max_eigenvalue_scaled"],
        "strong_stability_sum": strong_stability_sum(model, cert.K0),
        "lmi_solves": result.lmi_solves,
        "solve_time_s": elapsed,
    }


def run_envelope(
    well: Well, cert: Certificate, omega0: float, trials: int, duration: float, seed: int
) -> dict[str, Any]:
    if not verify_certificate(cert)["feasible"]:
        raise CertificateError("certificate does not verify: there is no envelope to check")
    return check_envelope(well, cert, omega0, trials, duration, seed)


def run_analyze(
    well: Well, cert: Certificate, omega0: float, derivative_filter: float
) -> dict[str, Any]:
    if cert.K0.size != 1:
        raise CertificateError("gains: analyze handles the scalar drillstring model")
    m = cert.model
    k0, k1 = float(cert.K0[0, 0]), float(cert.K1[0, 0])
    z_bar = closed_loop_equilibrium(well, omega0, k1)
    # slope of T_nl at z_bar: d/dz [W R (mu_c + (mu_s - mu_c) e^{-g z})] for z > 0
    g = well.stribeck_decay / well.stribeck_velocity_rad_s
    slope = (
        -well.weight_on_bit_n
        * well.bit_radius_m
        * (well.mu_static - well.mu_coulomb)
        * g
        * math.exp(-g * z_bar)
    )
    base = dict(
        a0=float(m.A0[0, 0]),
        a1=float(m.A1[0, 0]),
        d=float(m.D[0, 0]),
        b=float(m.B[0, 0]),
        c0=float(m.C0[0, 0]),
        c1=float(m.C1[0, 0]),
        tau=m.tau,
        K0=k0,
        K1=k1,
        friction_slope=slope,
    )
    cases: dict[str, Any] = {}
    for name, factor in (
        ("matched", None),
        ("tau_plus_5pct", 1 + MISMATCH),
        ("tau_minus_5pct", 1 - MISMATCH),
    ):
        # the string's delay changes by the factor; the controller keeps the nominal tau
        params = dict(base)
        if factor is not None:
            params["tau"] = m.tau * factor
            params["controller_tau"] = m.tau
        cases[name] = analyse(LoopParameters(**params))
        cases[f"{name}_filtered"] = analyse(
            LoopParameters(**params, derivative_filter_s=derivative_filter)
        )
    return {
        "omega0": omega0,
        "z_bar": z_bar,
        "friction_slope": slope,
        "derivative_filter_s": derivative_filter,
        **cases,
    }
