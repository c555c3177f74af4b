"""Synthesis with cvxpy/Clarabel, the envelope in simulation, and the linear analysis."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from controller.laws.paper import PAPER_K0, PAPER_K1
from hil.certify.commands import run_analyze
from hil.certify.design_model import synthesis_model
from hil.certify.envelope import check_envelope
from hil.certify.synthesis.bounds import certificate_bounds
from hil.certify.synthesis.certificate import LinearModel
from hil.certify.synthesis.solve import (
    SynthesisError,
    certify_gains,
    largest_sigma,
    strong_stability_sum,
    synthesize_gains,
)
from hil.certify.synthesis.verify import verify_certificate
from hil.cli import main
from hil.engines.simulate import EngineOptions, simulate
from hil.scenarios.scenario import engagement

pytestmark = pytest.mark.solver

PAPER = (np.array([[PAPER_K0]]), np.array([[PAPER_K1]]))


@pytest.fixture(scope="module")
def model(well):
    return synthesis_model(well)


@pytest.fixture(scope="module")
def paper_certificate(model):
    return certify_gains(model, *PAPER, sigma=1.5, omega_bound=0.8).certificate


def test_paper_gains_have_a_certificate_at_sigma_1_5(paper_certificate):
    report = verify_certificate(paper_certificate)
    assert report["feasible"] is True
    assert report["max_eigenvalue_scaled"] < 0.0
    assert report["printed_theorem"] is False
    assert report["ultimate_bound"] > 0.0


def test_own_gains_certify_a_smaller_bound(model, paper_certificate):
    ours = synthesize_gains(model, 1.5, 0.8, *PAPER)
    assert verify_certificate(ours.certificate)["feasible"]
    assert ours.ultimate_bound < 0.95 * certificate_bounds(paper_certificate).ultimate_bound


def test_strongly_stable_synthesis_keeps_the_difference_operator_robust(model):
    result = synthesize_gains(
        model, 1.5, 0.8, np.array([[-0.035]]), PAPER[1], strong_stability_margin=0.02
    )
    assert verify_certificate(result.certificate)["feasible"]
    assert strong_stability_sum(model, result.certificate.K0) <= 0.98 + 1e-12


def test_largest_sigma_for_the_paper_gains(model):
    result = largest_sigma(model, 0.8, *PAPER, optimise_gains=False, tolerance=0.05)
    assert result.certificate.sigma > 1.5
    assert verify_certificate(result.certificate)["feasible"]
    with pytest.raises(SynthesisError):
        certify_gains(model, *PAPER, sigma=result.certificate.sigma + 0.2, omega_bound=0.8)


def test_a_two_state_model_is_certified(model):
    """The theorem is stated for n states and m inputs: two uncoupled strings, one input each."""

    def diag(x):
        return np.kron(np.eye(2), x)

    two = LinearModel(
        diag(model.A0),
        diag(model.A1),
        diag(model.D),
        diag(model.B),
        diag(model.C0),
        diag(model.C1),
        model.tau,
        model.f_bound,
    )
    cert = certify_gains(two, diag(PAPER[0]), diag(PAPER[1]), 1.5, 0.8).certificate
    assert cert.multipliers["P"].shape == (2, 2)
    assert verify_certificate(cert)["feasible"]


def test_envelope_holds_in_simulation(well, paper_certificate):
    report = check_envelope(well, paper_certificate, 40.0, trials=12, duration=10.0)
    assert report["trials_in_domain"] == 12
    assert report["holds"] is True
    assert report["violations"] == 0
    assert 0.0 < report["worst_ratio"] < 1.0


def test_envelope_check_catches_a_certificate_that_promises_too_much(well, paper_certificate):
    tight = dataclasses.replace(
        paper_certificate,
        beta=1e-6 * paper_certificate.beta,
        beta_f=1e-6 * paper_certificate.beta_f,
        beta_fd=1e-6 * paper_certificate.beta_fd,
    )
    report = check_envelope(well, tight, 40.0, trials=4, duration=10.0)
    assert report["holds"] is False
    assert report["violations"] > 0


def test_analysis_and_simulation_agree_on_delay_mismatch(well, paper_certificate):
    tau = well.constants().tau
    report = run_analyze(well, paper_certificate, 40.0, derivative_filter=0.05)
    assert report["matched"]["stable"] is True
    assert report["tau_plus_5pct"]["stable"] is False
    assert report["matched"]["difference_operator"]["strongly_stable"] is False

    def swing(k0, controller_tau):
        scenario = engagement(
            40.0,
            "paper",
            duration_s=25.0,
            tuning={"k0": k0, "k1": PAPER_K1},
            well=well,
            tables={"scenario": {"disturbance": 0.1}, "law": {"tau": controller_tau or 0.0}},
        )
        trace = simulate(
            scenario, EngineOptions(every_step=True, ideal_actuator=True, exact_sensing=True)
        )
        return float(np.ptp(trace.top_drive_speed[trace.t > 20.0]))

    # the string is 5 % longer than the controller's tau: the paper's gains diverge
    assert swing(PAPER_K0, tau / 1.05) > 100.0
    # gains with |d| + |b K0| < 1: analysis and simulation both call them stable
    robust = dataclasses.replace(paper_certificate, K0=np.array([[-0.02]]))
    robust_report = run_analyze(well, robust, 40.0, derivative_filter=0.05)
    assert robust_report["tau_plus_5pct"]["stable"] is True
    assert robust_report["matched"]["difference_operator"]["strongly_stable"] is True
    assert swing(-0.02, tau / 1.05) < 1.0


def test_synthesize_and_verify_cli(tmp_path, capsys):
    out = tmp_path / "cert.json"
    assert main(["synthesize", "--sigma", "1.5", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["feasible"] is True
    assert (
        main(["verify", str(out), "--mu", str(2 * summary["ultimate_bound"]), "--phi-norm", "100"])
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["feasible"] is True
    assert report["t_star_value"] > 0.0
    assert main(["synthesize", "--sigma", "-1", "--out", str(out)]) == 2
