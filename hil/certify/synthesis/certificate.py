"""Practical-stability certificates of Theorem 2: the JSON form, its validation and its model.

A certificate is::

    {"sigma": 1.5, "omega_bound": 0.8,
     "model": {"a0", "a1", "d", "b", "c0", "c1", "tau", "f_bound"},     (optional)
     "gains": {"K0", "K1"},
     "multipliers": {"P", "S", "R", "P2", ..., "P11", "beta", "beta_f", "beta_fd"}}

for the system (18) in closed loop with (20)::

    x'(t) + D x'(t-2tau) = A0 x(t) + A1 x(t-2tau) + B u(t-tau)
                           + C0 f(t) + C1 f(t-2tau) + omega,
    u(t-tau) = K0 x'(t-2tau) + K1 x(t-2tau),
    omega^T K_omega omega <= 1,  K_omega = I / omega_bound.

Scalars stand for 1x1 matrices; nested lists give the n-state, m-input, q-nonlinearity
case.  ``f_bound`` is the bound |f| <= f_bound that the S-procedure weights ``beta_f``
(on f(t)) and ``beta_fd`` (on f(t - 2tau)) use; a certificate without ``beta_f`` and
``beta_fd`` is read as the printed theorem, which has no such terms.  The optional
multiplier ``Q`` (n x n, symmetric) is the neutral term added to the functional (22),
see :mod:`hil.certify.synthesis.phi`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

MODEL_KEYS = ("a0", "a1", "d", "b", "c0", "c1", "tau", "f_bound")
MATRIX_MULTIPLIERS = ("P", "S", "R", "P2", "P3", "P4", "P5", "P6", "P7", "P8", "P9", "P10", "P11")
SYMMETRIC_MULTIPLIERS = ("P", "S", "R", "Q")
OPTIONAL_MATRIX_MULTIPLIERS = ("Q",)
SCALAR_MULTIPLIERS = ("beta", "beta_f", "beta_fd")


class CertificateError(ValueError):
    """A certificate is malformed; the message names the field."""


@dataclass(frozen=True)
class LinearModel:
    """The matrices of (18); ``f_bound`` is None for the printed theorem."""

    A0: np.ndarray
    A1: np.ndarray
    D: np.ndarray
    B: np.ndarray
    C0: np.ndarray
    C1: np.ndarray
    tau: float
    f_bound: float | None

    @property
    def n(self) -> int:
        return int(self.A0.shape[0])

    @property
    def m(self) -> int:
        return int(self.B.shape[1])

    @property
    def q(self) -> int:
        return int(self.C0.shape[1])

    def natural_state_scale(self) -> float:
        """The state deviation the bounded f can drive, ||C0|| f_bound / ||A0|| (at least 1)."""
        if self.f_bound is None:
            return 1.0
        a0 = max(float(np.linalg.norm(self.A0, 2)), 1e-12)
        return max(1.0, float(np.linalg.norm(self.C0, 2)) * self.f_bound / a0)

    def rescaled(self, state_scale: float) -> LinearModel:
        """The system in x / state_scale and f / f_bound (bound 1); the gains are unchanged.

        With x = s x~, u = s u~, omega = s omega~, f = f_bound f~, (18) keeps A0, A1, D, B
        and becomes C0 f_bound / s, C1 f_bound / s; the omega bound divides by s^2.
        """
        if self.f_bound is None:
            raise ValueError("rescaling needs f_bound")
        k = self.f_bound / state_scale
        return LinearModel(
            self.A0, self.A1, self.D, self.B, self.C0 * k, self.C1 * k, self.tau, 1.0
        )

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "a0": _to_json(self.A0),
            "a1": _to_json(self.A1),
            "d": _to_json(self.D),
            "b": _to_json(self.B),
            "c0": _to_json(self.C0),
            "c1": _to_json(self.C1),
            "tau": self.tau,
        }
        if self.f_bound is not None:
            out["f_bound"] = self.f_bound
        return out


@dataclass(frozen=True)
class Certificate:
    sigma: float
    omega_bound: float
    model: LinearModel
    K0: np.ndarray
    K1: np.ndarray
    multipliers: dict[str, np.ndarray]
    beta: float
    beta_f: float | None
    beta_fd: float | None

    @property
    def printed_theorem(self) -> bool:
        """True when the certificate has no S-procedure terms on f (Theorem 2 as printed)."""
        return self.beta_f is None

    @property
    def beta_total(self) -> float:
        return self.beta + (self.beta_f or 0.0) + (self.beta_fd or 0.0)

    def as_json(self) -> dict[str, Any]:
        mult: dict[str, Any] = {k: _to_json(v) for k, v in self.multipliers.items()}
        mult["beta"] = self.beta
        if self.beta_f is not None:
            mult["beta_f"] = self.beta_f
            mult["beta_fd"] = self.beta_fd
        return {
            "sigma": self.sigma,
            "omega_bound": self.omega_bound,
            "model": self.model.as_json(),
            "gains": {"K0": _to_json(self.K0), "K1": _to_json(self.K1)},
            "multipliers": mult,
        }


def _to_json(a: np.ndarray) -> Any:
    return float(a[0, 0]) if a.size == 1 else a.tolist()


def _matrix(value: Any, field: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise CertificateError(f"{field}: expected a number or a nested list of numbers") from None
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.size == 0:
        raise CertificateError(f"{field}: expected a scalar or a matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise CertificateError(f"{field}: must be finite")
    return a


def _scalar(value: Any, field: str, positive: bool = False, non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CertificateError(f"{field}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise CertificateError(f"{field}: must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise CertificateError(f"{field}: must be > 0, got {v}")
    if non_negative and v < 0.0:
        raise CertificateError(f"{field}: must be >= 0, got {v}")
    return v


def _section(data: dict[str, Any], key: str) -> dict[str, Any]:
    if key not in data:
        raise CertificateError(f"missing field {key}")
    section = data[key]
    if not isinstance(section, dict):
        raise CertificateError(f"{key}: expected an object")
    return section


def _require_shape(a: np.ndarray, shape: tuple[int, int], field: str) -> None:
    if a.shape != shape:
        raise CertificateError(f"{field}: expected shape {shape}, got {a.shape}")


def parse_model(section: dict[str, Any], prefix: str = "model") -> LinearModel:
    for key in ("a0", "a1", "d", "b", "c0", "c1", "tau"):
        if key not in section:
            raise CertificateError(f"missing field {prefix}.{key}")
    A0 = _matrix(section["a0"], f"{prefix}.a0")
    n = A0.shape[0]
    _require_shape(A0, (n, n), f"{prefix}.a0")
    A1 = _matrix(section["a1"], f"{prefix}.a1")
    _require_shape(A1, (n, n), f"{prefix}.a1")
    D = _matrix(section["d"], f"{prefix}.d")
    _require_shape(D, (n, n), f"{prefix}.d")
    B = _matrix(section["b"], f"{prefix}.b")
    if B.shape[0] != n:
        B = B.T if B.shape[1] == n else B
    if B.shape[0] != n:
        raise CertificateError(f"{prefix}.b: expected {n} rows, got shape {B.shape}")
    C0 = _matrix(section["c0"], f"{prefix}.c0")
    if C0.shape[0] != n:
        raise CertificateError(f"{prefix}.c0: expected {n} rows, got shape {C0.shape}")
    C1 = _matrix(section["c1"], f"{prefix}.c1")
    _require_shape(C1, C0.shape, f"{prefix}.c1")
    if np.max(np.abs(np.linalg.eigvals(D))) >= 1.0:
        raise CertificateError(f"{prefix}.d: D must be Schur stable (Theorem 2)")
    tau = _scalar(section["tau"], f"{prefix}.tau", positive=True)
    f_bound = None
    if section.get("f_bound") is not None:
        f_bound = _scalar(section["f_bound"], f"{prefix}.f_bound", positive=True)
    return LinearModel(A0, A1, D, B, C0, C1, tau, f_bound)


def parse_certificate(data: Any, default_model: LinearModel | None = None) -> Certificate:
    """Validate a decoded certificate; ``default_model`` stands in for a missing ``model``."""
    if not isinstance(data, dict):
        raise CertificateError("certificate: expected a JSON object")
    if "sigma" not in data:
        raise CertificateError("missing field sigma")
    sigma = _scalar(data["sigma"], "sigma", positive=True)
    if "omega_bound" not in data:
        raise CertificateError("missing field omega_bound")
    omega_bound = _scalar(data["omega_bound"], "omega_bound", positive=True)
    if "model" in data:
        model = parse_model(_section(data, "model"))
    elif default_model is not None:
        model = default_model
    else:
        raise CertificateError("missing field model (and no well to derive it from)")
    n, m, q = model.n, model.m, model.q
    gains = _section(data, "gains")
    K = {}
    for key in ("K0", "K1"):
        if key not in gains:
            raise CertificateError(f"missing field gains.{key}")
        K[key] = _matrix(gains[key], f"gains.{key}")
        _require_shape(K[key], (m, n), f"gains.{key}")
    mult = _section(data, "multipliers")
    shapes = {
        "P": (n, n),
        "S": (n, n),
        "R": (n, n),
        "P2": (n, n),
        "P3": (n, n),
        "P4": (n, n),
        "P5": (n, m),
        "P6": (n, q),
        "P7": (n, q),
        "P8": (n, n),
        "P9": (m, m),
        "P10": (m, n),
        "P11": (m, n),
    }
    matrices: dict[str, np.ndarray] = {}
    for key in MATRIX_MULTIPLIERS:
        field = f"multipliers.{key}"
        if key not in mult:
            raise CertificateError(f"missing field {field}")
        a = _matrix(mult[key], field)
        _require_shape(a, shapes[key], field)
        if key in SYMMETRIC_MULTIPLIERS and not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
            raise CertificateError(f"{field}: must be symmetric")
        matrices[key] = a
    for key in OPTIONAL_MATRIX_MULTIPLIERS:
        if key in mult:
            field = f"multipliers.{key}"
            a = _matrix(mult[key], field)
            _require_shape(a, (n, n), field)
            if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
                raise CertificateError(f"{field}: must be symmetric")
            matrices[key] = a
    if "beta" not in mult:
        raise CertificateError("missing field multipliers.beta")
    beta = _scalar(mult["beta"], "multipliers.beta", positive=True)
    has_f = [k in mult for k in ("beta_f", "beta_fd")]
    beta_f = beta_fd = None
    if any(has_f):
        if not all(has_f):
            missing = "beta_fd" if has_f[0] else "beta_f"
            raise CertificateError(
                f"missing field multipliers.{missing} (beta_f and beta_fd go together)"
            )
        beta_f = _scalar(mult["beta_f"], "multipliers.beta_f", non_negative=True)
        beta_fd = _scalar(mult["beta_fd"], "multipliers.beta_fd", non_negative=True)
        if model.f_bound is None:
            raise CertificateError("model.f_bound: needed with beta_f and beta_fd")
    return Certificate(sigma, omega_bound, model, K["K0"], K["K1"], matrices, beta, beta_f, beta_fd)
