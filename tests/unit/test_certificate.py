"""Theorem 2's Phi, certificates and their validation (no solver needed)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hil.certify.design_model import synthesis_model
from hil.certify.synthesis.certificate import CertificateError, parse_certificate
from hil.certify.synthesis.phi import BLOCKS, block_sizes, phi_matrix
from hil.certify.synthesis.verify import verify_certificate
from hil.cli import main

PRINTED = Path(__file__).resolve().parents[2] / "deploy" / "certificates" / "paper_printed.json"


@pytest.fixture(scope="module")
def model(well):
    return synthesis_model(well)


def _printed():
    return json.loads(PRINTED.read_text())


def _random_certificate(model, rng, with_f=True, with_q=False):
    data = _printed()
    mult = {
        k: float(rng.normal())
        for k in ("P2", "P3", "P4", "P5", "P6", "P7", "P8", "P9", "P10", "P11")
    }
    mult.update(
        P=float(rng.uniform(1, 2)), S=float(rng.uniform(1, 2)), R=float(rng.uniform(1, 2)), beta=1.0
    )
    if with_f:
        mult.update(beta_f=0.5, beta_fd=0.25)
    data["multipliers"] = mult
    data["gains"] = {"K0": float(rng.normal()), "K1": float(rng.normal())}
    if with_q:
        mult["Q"] = float(rng.uniform(0.1, 1))
    return parse_certificate(data, model)


def _index(model, block):
    sizes = block_sizes(model)
    start = sum(sizes[b] for b in BLOCKS[: BLOCKS.index(block)])
    return start


def test_the_printed_solution_is_not_a_certificate(model):
    report = verify_certificate(parse_certificate(_printed(), model))
    assert report["printed_theorem"] is True
    assert report["feasible"] is False
    assert report["max_eigenvalue"] > 0.0
    # the paper's own constants of Lemma 1 are recovered: 3.0497 and 0.1146
    assert report["alpha2_as_printed"] / report["alpha1"] == pytest.approx(3.0497, abs=5e-4)
    assert report["ultimate_bound"] == pytest.approx(0.1146, abs=1e-4)


def test_phi_entries_agree_with_the_printed_entries_that_have_no_typo(model):
    rng = np.random.default_rng(0)
    cert = _random_certificate(model, rng)
    phi = phi_matrix(cert)
    m, k = cert.multipliers, {"K0": cert.K0[0, 0], "K1": cert.K1[0, 0]}
    s = {key: float(v[0, 0]) for key, v in m.items()}
    a0, a1, d, b = (float(x[0, 0]) for x in (model.A0, model.A1, model.D, model.B))
    c0 = float(model.C0[0, 0])
    e = math.exp(-2 * cert.sigma * model.tau)
    i = {blk: _index(model, blk) for blk in BLOCKS}
    assert phi[i["x"], i["x"]] == pytest.approx(
        2 * a0 * s["P2"] + s["S"] - e * s["R"] + cert.sigma * s["P"]
    )
    assert phi[i["x"], i["xd"]] == pytest.approx(e * s["R"] + s["P2"] * a1)
    assert phi[i["x"], i["xdot"]] == pytest.approx(s["P"] - s["P2"] + a0 * s["P3"])
    assert phi[i["xdot"], i["xdot"]] == pytest.approx(4 * model.tau**2 * s["R"] - 2 * s["P3"])
    assert phi[i["xd"], i["xd"]] == pytest.approx(-e * (s["S"] + s["R"]) + 2 * s["P11"] * k["K1"])
    assert phi[i["xdotd"], i["u"]] == pytest.approx(
        s["P4"] * b - d * s["P5"] + k["K0"] * s["P9"] - s["P10"]
    )
    assert phi[i["u"], i["u"]] == pytest.approx(2 * s["P5"] * b - 2 * s["P9"])
    # the row-2 reading: x_d against f is A1^T P6 (the print shifts it to P7)
    assert phi[i["xd"], i["f"]] == pytest.approx(a1 * s["P6"])
    assert phi[i["f"], i["f"]] == pytest.approx(2 * s["P6"] * c0 - 0.5 / model.f_bound**2)
    assert phi[i["w"], i["w"]] == pytest.approx(2 * s["P8"] - 1.0 / cert.omega_bound)


def _eta(model, **parts):
    sizes = block_sizes(model)
    return np.concatenate([np.atleast_1d(parts.get(b, np.zeros(sizes[b]))) for b in BLOCKS])


def _bound23(s, sigma, tau, x, xd, xdot):
    """(23) written out for scalars: 2 x P x' + sigma P x^2 + S x^2 - e S x_d^2
    - e R (x - x_d)^2 + 4 tau^2 R x'^2, with e = exp(-2 sigma tau)."""
    e = math.exp(-2 * sigma * tau)
    return (
        2 * x * s["P"] * xdot
        + sigma * s["P"] * x**2
        + s["S"] * x**2
        - e * s["S"] * xd**2
        - e * s["R"] * (x - xd) ** 2
        + 4 * tau**2 * s["R"] * xdot**2
    )


def test_null_terms_vanish_on_trajectories(model):
    """On eta consistent with (18) and (20), eta^T Phi eta is the bound (23) alone, plus (25)."""
    rng = np.random.default_rng(1)
    cert = _random_certificate(model, rng, with_f=False)
    phi = phi_matrix(cert)
    s = {key: float(v[0, 0]) for key, v in cert.multipliers.items()}
    K0, K1 = cert.K0[0, 0], cert.K1[0, 0]
    a0, a1, d, b = (float(x[0, 0]) for x in (model.A0, model.A1, model.D, model.B))
    c0, c1 = float(model.C0[0, 0]), float(model.C1[0, 0])
    for _ in range(20):
        x, xd, xdd, f, fd, w = rng.normal(size=6)
        u = K0 * xdd + K1 * xd
        xdot = -d * xdd + a0 * x + a1 * xd + b * u + c0 * f + c1 * fd + w
        eta = _eta(model, x=x, xd=xd, xdot=xdot, xdotd=xdd, u=u, f=f, fd=fd, w=w)
        bound23 = _bound23(s, cert.sigma, model.tau, x, xd, xdot)
        assert eta @ phi @ eta == pytest.approx(
            bound23 - cert.beta * w**2 / cert.omega_bound, rel=1e-9
        )


def test_printed_theorem_is_infeasible_along_two_consistent_directions(model):
    rng = np.random.default_rng(2)
    for _ in range(10):
        cert = _random_certificate(model, rng, with_f=False)
        phi = phi_matrix(cert)
        c0 = float(model.C0[0, 0])
        friction = _eta(model, xdot=c0, f=1.0)
        assert friction @ phi @ friction > 0.0
        K0 = cert.K0[0, 0]
        slope = float(model.B[0, 0]) * K0 - float(model.D[0, 0])
        neutral = _eta(model, xdot=slope, xdotd=1.0, u=K0)
        assert neutral @ phi @ neutral >= 0.0


def test_neutral_term_q_gives_the_xdotd_direction_a_negative_weight(model):
    rng = np.random.default_rng(3)
    cert = _random_certificate(model, rng, with_q=True)
    phi = phi_matrix(cert)
    i = _index(model, "xdotd")
    without = _random_certificate(model, np.random.default_rng(3), with_q=False)
    drop = phi_matrix(without)[i, i] - phi[i, i]
    assert drop == pytest.approx(
        math.exp(-2 * cert.sigma * model.tau) * cert.multipliers["Q"][0, 0]
    )


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d.pop("sigma"), "sigma"),
        (lambda d: d["multipliers"].pop("P7"), "multipliers.P7"),
        (lambda d: d["gains"].update(K0=float("nan")), "gains.K0"),
        (lambda d: d["multipliers"].update(P=[[1.0, 2.0], [0.0, 1.0]]), "multipliers.P"),
        (lambda d: d["multipliers"].update(beta_f=1.0), "multipliers.beta_fd"),
        (lambda d: d["multipliers"].update(beta=-1.0), "multipliers.beta"),
        (lambda d: d.update(omega_bound="big"), "omega_bound"),
        (lambda d: d["multipliers"].update(S="x"), "multipliers.S"),
    ],
)
def test_malformed_certificates_name_the_field(model, mutate, field):
    data = _printed()
    mutate(data)
    with pytest.raises(CertificateError, match=field.replace(".", r"\.")):
        parse_certificate(data, model)


def test_non_symmetric_p_in_a_two_state_model_is_refused():
    data = {
        "sigma": 1.0,
        "omega_bound": 1.0,
        "model": {
            "a0": [[-1, 0], [0, -2]],
            "a1": [[0, 0], [0, 0]],
            "d": [[0, 0], [0, 0]],
            "b": [[1], [0]],
            "c0": [[0], [0]],
            "c1": [[0], [0]],
            "tau": 0.1,
        },
        "gains": {"K0": [[0, 0]], "K1": [[0, 0]]},
        "multipliers": {k: [[1, 0], [0, 1]] for k in ("P", "S", "R", "P2", "P3", "P4", "P8")},
    }
    data["multipliers"].update(
        P5=[[0], [0]], P6=[[0], [0]], P7=[[0], [0]], P9=1.0, P10=[[0, 0]], P11=[[0, 0]], beta=1.0
    )
    assert verify_certificate(parse_certificate(data))["sigma"] == 1.0
    data["multipliers"]["P"] = [[1, 0.5], [0, 1]]
    with pytest.raises(CertificateError, match=r"multipliers\.P: must be symmetric"):
        parse_certificate(data)
    data["multipliers"]["P"] = [[1, 0], [0, 1]]
    data["multipliers"]["P5"] = [[0, 0]]
    with pytest.raises(CertificateError, match=r"multipliers\.P5: expected shape"):
        parse_certificate(data)


def test_verify_cli(tmp_path, capsys):
    assert main(["verify", str(PRINTED)]) == 1  # the check ran, and failed
    report = json.loads(capsys.readouterr().out)
    assert report["feasible"] is False
    synthesized = PRINTED.with_name("synthesized_sigma1.5.json")
    assert main(["verify", str(synthesized)]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "certificate holds"
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["verify", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err


def test_the_whole_quadratic_form_with_q_and_the_s_procedure_terms(model):
    """eta^T Phi eta against the scalar sum written out from (23), the neutral term Q,
    both null terms of (24), (25) and the S-procedure terms, for any eta (not only
    those on trajectories): every term counts, with its sign and its scale."""
    rng = np.random.default_rng(4)
    cert = _random_certificate(model, rng, with_f=True, with_q=True)
    phi = phi_matrix(cert)
    s = {key: float(v[0, 0]) for key, v in cert.multipliers.items()}
    K0, K1 = cert.K0[0, 0], cert.K1[0, 0]
    a0, a1, d, b = (float(x[0, 0]) for x in (model.A0, model.A1, model.D, model.B))
    c0, c1 = float(model.C0[0, 0]), float(model.C1[0, 0])
    e = math.exp(-2 * cert.sigma * model.tau)
    fb2 = model.f_bound**2
    for _ in range(20):
        x, xd, xdot, xdd, u, f, fd, w = rng.normal(size=8)
        eta = _eta(model, x=x, xd=xd, xdot=xdot, xdotd=xdd, u=u, f=f, fd=fd, w=w)
        bound23 = _bound23(s, cert.sigma, model.tau, x, xd, xdot)
        neutral = s["Q"] * xdot**2 - e * s["Q"] * xdd**2
        first = (
            s["P2"] * x
            + s["P3"] * xdot
            + s["P4"] * xdd
            + s["P5"] * u
            + s["P6"] * f
            + s["P7"] * fd
            + s["P8"] * w
        )
        model18 = -xdot - d * xdd + a0 * x + a1 * xd + b * u + c0 * f + c1 * fd + w
        second = s["P9"] * u + s["P10"] * xdd + s["P11"] * xd
        law20 = -u + K0 * xdd + K1 * xd
        perturbation = -cert.beta * w**2 / cert.omega_bound
        s_procedure = -cert.beta_f * f**2 / fb2 - cert.beta_fd * fd**2 / fb2
        expected = (
            bound23
            + neutral
            + 2 * first * model18
            + 2 * second * law20
            + perturbation
            + s_procedure
        )
        assert eta @ phi @ eta == pytest.approx(expected, rel=1e-9, abs=1e-9)
    assert (cert.beta_f, cert.beta_fd) == (0.5, 0.25)  # two different scales: both count


def _numpy_phi(cert, substitute_law=False, blocks=BLOCKS):
    from hil.certify.synthesis.phi import assemble, phi_terms

    mult = dict(cert.multipliers)
    mult.update(beta=cert.beta, beta_f=cert.beta_f, beta_fd=cert.beta_fd)
    terms = phi_terms(
        cert.model, cert.K0, cert.K1, mult, cert.sigma, cert.omega_bound, True, substitute_law
    )
    sizes = block_sizes(cert.model)
    return assemble(terms, sizes, lambda r, c: np.zeros((r, c)), np.block, blocks)


def test_the_law_substituted_phi_is_the_full_one_on_the_law_s_inputs(model):
    """With u(t - tau) = K0 x'_d + K1 x_d put in, the second null term vanishes and the
    input block drops out: on any eta whose u is the law's, the reduced form (P5 = 0)
    equals the full one."""
    from hil.certify.synthesis.phi import REDUCED_BLOCKS

    rng = np.random.default_rng(5)
    cert = _random_certificate(model, rng, with_f=True, with_q=True)
    cert.multipliers["P5"] = np.zeros_like(cert.multipliers["P5"])
    full = _numpy_phi(cert)
    reduced = _numpy_phi(cert, substitute_law=True, blocks=REDUCED_BLOCKS)
    K0, K1 = cert.K0[0, 0], cert.K1[0, 0]
    for _ in range(10):
        x, xd, xdot, xdd, f, fd, w = rng.normal(size=7)
        u = K0 * xdd + K1 * xd
        eta = _eta(model, x=x, xd=xd, xdot=xdot, xdotd=xdd, u=u, f=f, fd=fd, w=w)
        short = np.array([x, xd, xdot, xdd, f, fd, w])
        assert short @ reduced @ short == pytest.approx(eta @ full @ eta, rel=1e-9)
    assert reduced.shape == (7, 7) and full.shape == (8, 8)


def test_assemble_fills_the_blocks_no_term_touches_with_zeros():
    from hil.certify.synthesis.phi import assemble

    sizes = {"a": 1, "b": 2}
    got = assemble(
        [("a", "a", np.array([[3.0]])), ("a", "a", np.array([[1.0]]))],
        sizes,
        lambda r, c: np.zeros((r, c)),
        np.block,
        ("a", "b"),
    )
    assert got.tolist() == [[4.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]


def test_the_perturbation_and_s_procedure_terms_are_diagonal_on_two_states():
    """A two-state model: the -beta/omega_bar and -beta_f/f_bar^2 terms are multiples of
    the identity (off the diagonal: zero, not a division by zero)."""
    from hil.certify.synthesis.certificate import LinearModel
    from hil.certify.synthesis.phi import _add_perturbation_terms

    two = LinearModel(
        A0=np.eye(2),
        A1=np.eye(2),
        D=np.eye(2),
        B=np.ones((2, 1)),
        C0=np.ones((2, 2)),
        C1=np.ones((2, 2)),
        tau=0.4,
        f_bound=2.0,
    )
    terms = []
    _add_perturbation_terms(
        lambda block, M: terms.append((block, M)),
        two,
        {"beta": 3.0, "beta_f": 8.0, "beta_fd": 4.0},
        1.5,
        True,
    )
    got = dict(terms)
    assert np.array_equal(got["w"], -2.0 * np.eye(2))  # beta / omega_bar
    assert np.array_equal(got["f"], -2.0 * np.eye(2))  # beta_f / f_bar^2
    assert np.array_equal(got["fd"], -1.0 * np.eye(2))
