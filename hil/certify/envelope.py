"""Does the certified envelope (13) hold on the drillstring?  Simulation from many histories.

The certificate speaks of x = z - z_bar, the bit speed's deviation from the closed
loop's own equilibrium z_bar under the certificate's gains, with f the friction
deviation T_nl(z) - T_nl(z_bar) (:mod:`hil.certify.design_model`).  Each trial starts the
drillstring from a random smooth history phi on [-2tau, 0] (the law having run on it
too), adds the bounded disturbance |omega| <= sqrt(omega_bound) of the certificate, and
checks ||x(t)||^2 <= e^{-sigma t} (alpha2/alpha1 ||phi||_h^2 - mu) + mu at every sample,
with ||phi||_h = max(sup |phi|, sup |phi'|).  The certificate's f bound holds while the
bit slides forward; a trial whose bit stops has left that domain and is counted apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from controller.laws import LawContext
from controller.laws.paper import PaperLaw, PaperTuning
from hil.certify.synthesis.bounds import certificate_bounds
from hil.certify.synthesis.certificate import Certificate
from hil.engines.simulate import EngineOptions, simulate
from hil.scenarios.scenario import engagement
from plant_emulator.friction import sliding_bit_torque
from plant_emulator.stepper import DrillstringStepper
from rigkit.well import Well


def closed_loop_equilibrium(well: Well, omega0: float, k1: float) -> float:
    """z_bar with T(z_bar) = c_a (Omega_bar - z_bar), Omega_bar = Omega0 + K1 (z_bar - Omega0)."""
    c_eff = well.top_damping_n_m_s * (1.0 - k1)

    def residual(z: float) -> float:
        return float(sliding_bit_torque(well, z)) - c_eff * (omega0 - z)

    if c_eff <= 0.0 or residual(1e-9) >= 0.0:
        raise ValueError(
            f"no sliding equilibrium at Omega0 = {omega0} with K1 = {k1}: the law stalls the bit"
        )
    return float(brentq(residual, 1e-9, omega0, xtol=1e-12))


def paper_commands(
    k0: float, k1: float, omega0: float, z: np.ndarray, zdot: np.ndarray
) -> np.ndarray:
    """Omega of (26) for each (z(t - tau), z'(t - tau)), by the controller's own law."""
    law = PaperLaw(PaperTuning(k0, k1), LawContext(omega0, 0.0, -math.inf, math.inf))
    p, s = law.params, law.state
    pairs = zip(z, zdot, strict=True)
    return np.array([law.update(p, s, zi, di, 0.0, 0.0, 0.0) for zi, di in pairs])


@dataclass(frozen=True)
class EnvelopeTrial:
    phi_norm: float
    worst_ratio: float
    violations: int
    left_domain: bool


class RandomHistory:
    """phi(t) = offset + two sines, |phi| <= 0.4 z_bar: smooth, the bit keeps sliding."""

    def __init__(self, rng: np.random.Generator, z_bar: float):
        scale = 0.4 * z_bar
        self.offset = rng.uniform(-0.5, 0.5) * scale
        self.amplitude = rng.uniform(0.0, 0.25, size=2) * scale
        self.frequency = rng.uniform(0.3, 12.0, size=2)
        self.phase = rng.uniform(0.0, 2.0 * np.pi, size=2)

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arg = self.frequency[:, None] * t[None, :] + self.phase[:, None]
        phi = self.offset + np.sum(self.amplitude[:, None] * np.sin(arg), axis=0)
        dphi = np.sum((self.amplitude * self.frequency)[:, None] * np.cos(arg), axis=0)
        return phi, dphi


def check_envelope(
    well: Well,
    cert: Certificate,
    omega0: float,
    trials: int = 20,
    duration: float = 12.0,
    seed: int = 0,
) -> dict[str, Any]:
    """Run ``trials`` closed loops and compare ||x(t)||^2 with the envelope (13)."""
    if cert.K0.size != 1:
        raise ValueError("envelope checks run on the scalar drillstring model only")
    k0, k1 = float(cert.K0[0, 0]), float(cert.K1[0, 0])
    z_bar = closed_loop_equilibrium(well, omega0, k1)
    bounds = certificate_bounds(cert)
    rng = np.random.default_rng(seed)
    tau = well.constants().tau
    results = []
    for trial in range(trials):
        stepper = DrillstringStepper(well, omega0)
        t_hist = stepper.history_times
        history = RandomHistory(rng, z_bar)
        phi, dphi = history(t_hist)
        # the law has run on the history: Omega(theta) from z(theta - tau), z'(theta - tau)
        lag_phi, lag_dphi = history(t_hist - tau)
        omega_hist = paper_commands(k0, k1, omega0, z_bar + lag_phi, lag_dphi)
        stepper.set_history(z_bar + phi, dphi, omega_hist)
        scenario = engagement(
            omega0,
            "paper",
            duration_s=duration,
            tuning={"k0": k0, "k1": k1},
            well=well,
            tables={"scenario": {"disturbance": math.sqrt(cert.omega_bound), "seed": seed + trial}},
        )
        exact = EngineOptions(derivative="exact", every_step=True, ideal_actuator=True)
        trace = simulate(scenario, exact, stepper)
        window = t_hist >= -2 * tau
        phi_norm = float(max(np.max(np.abs(phi[window])), np.max(np.abs(dphi[window]))))
        x2 = (trace.bit_speed - z_bar) ** 2
        envelope = bounds.envelope(trace.t, phi_norm)
        results.append(
            EnvelopeTrial(
                phi_norm=phi_norm,
                worst_ratio=float(np.max(x2 / envelope)),
                violations=int(np.count_nonzero(x2 > envelope)),
                left_domain=bool(np.any(trace.bit_speed <= 0.0)),
            )
        )
    in_domain = [r for r in results if not r.left_domain]
    return {
        "omega0": omega0,
        "z_bar": z_bar,
        "trials": trials,
        "trials_in_domain": len(in_domain),
        "samples_per_trial": math.ceil(duration / DrillstringStepper(well, omega0).grid.step) + 1,
        "violations": int(sum(r.violations for r in in_domain)),
        "worst_ratio": max((r.worst_ratio for r in in_domain), default=math.nan),
        "holds": bool(in_domain) and all(r.violations == 0 for r in in_domain),
        "ultimate_bound": bounds.ultimate_bound,
        "alpha_ratio": bounds.alpha_ratio,
        "largest_phi_norm": max(r.phi_norm for r in results),
        "disturbance_bound": math.sqrt(cert.omega_bound),
    }
