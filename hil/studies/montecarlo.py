"""``stickslip montecarlo``: how likely stick-slip is when the well is only known to
within stated bounds.

Each sample draws every uncertain parameter uniformly within +-its relative bound of the
study well's value (default: both friction coefficients and the weight on bit, +-20 %),
from one seeded generator, so a study is the same list of samples wherever it runs.  A
sample runs like a cell of ``stickslip map`` (the law tuned on the nominal well).  The
probability of stick-slip is the share of samples whose bit is stuck for at least 1 % of
the metrics window, with a 95 % Wilson interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hil.studies.stick_slip_map import WELL_KEYS
from rigkit.well import Well

DEFAULT_UNCERTAINTY = {"mu_static": 0.2, "mu_coulomb": 0.2, "weight_on_bit_n": 0.2}
MAX_SAMPLES = 1_000_000
Z_95 = 1.959963984540054


def parse_uncertainty(text: str) -> tuple[str, float]:
    """``KEY=REL`` or ``KEY=PCT%``: a relative bound on one parameter (0 < REL < 1)."""
    key, sep, value = text.partition("=")
    if not sep:
        raise ValueError(f"--uncertainty {text!r}: expected KEY=REL or KEY=PCT%")
    if key not in WELL_KEYS:
        raise ValueError(f"--uncertainty {key}: unknown parameter; known: {', '.join(WELL_KEYS)}")
    try:
        bound = float(value[:-1]) / 100.0 if value.endswith("%") else float(value)
    except ValueError:
        raise ValueError(f"--uncertainty {text!r}: not a number") from None
    if not (math.isfinite(bound) and 0.0 < bound < 1.0):
        raise ValueError(f"--uncertainty {text!r}: the bound must lie in (0, 1) (0 %-100 %)")
    return key, bound


@dataclass(frozen=True)
class MonteCarloSpec:
    controller: str
    omega0: float
    samples: int
    uncertainty: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_UNCERTAINTY))
    setpoint: float | None = None
    duration_s: float = 30.0
    seed: int = 0
    tuning: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.samples <= MAX_SAMPLES:
            raise ValueError(f"--samples must lie in [1, {MAX_SAMPLES}], got {self.samples}")
        if not self.uncertainty:
            raise ValueError("--uncertainty: at least one parameter")
        if not (math.isfinite(self.omega0) and self.omega0 > 0.0):
            raise ValueError(f"--omega0 must be > 0, got {self.omega0!r}")

    def draws(self, well: Well) -> list[dict[str, float]]:
        """The samples' parameter values (SI), drawn from the seed alone."""
        rng = np.random.default_rng(self.seed)
        keys = sorted(self.uncertainty)
        factors = rng.uniform(-1.0, 1.0, size=(self.samples, len(keys)))
        return [
            {
                k: float(getattr(well, k) * (1.0 + self.uncertainty[k] * f))
                for k, f in zip(keys, row, strict=True)
            }
            for row in factors
        ]

    def run_spec(self) -> dict[str, Any]:
        """What every sample shares, as the map's cell function reads it."""
        return {
            "controller": self.controller,
            "omega0": self.omega0,
            "setpoint": self.setpoint,
            "duration_s": self.duration_s,
            "tuning": self.tuning or {},
            "seed": self.seed,
        }

    def as_dict(self) -> dict[str, Any]:
        return {**self.run_spec(), "samples": self.samples, "uncertainty": self.uncertainty}


def wilson_interval(hits: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a binomial proportion hits / n."""
    p = hits / n
    denom = 1.0 + Z_95**2 / n
    centre = (p + Z_95**2 / (2 * n)) / denom
    half = Z_95 * math.sqrt(p * (1.0 - p) / n + Z_95**2 / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def summary(spec: MonteCarloSpec, rows: list[dict[str, Any]]) -> dict[str, Any]:
    hits = sum(1 for row in rows if row["stick_slip"])
    low, high = wilson_interval(hits, len(rows))
    return {
        **spec.as_dict(),
        "stick_slip_samples": hits,
        "probability_stick_slip": hits / len(rows),
        "ci95": [low, high],
        "cells": rows,
    }
