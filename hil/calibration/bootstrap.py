"""Bootstrap intervals of a calibration's fits: whole groups of samples (slip phases, blocks
of time) drawn with replacement, and each key's 2.5 and 97.5 percentiles over the fits."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

MIN_GROUPS = 3  # fewer groups than this give no interval


def resampled(groups: list[np.ndarray], fits: int, seed: int) -> Iterator[np.ndarray]:
    """``fits`` resamples: as many groups as there are, drawn with replacement, their sample
    indices concatenated."""
    rng = np.random.default_rng(seed)
    for _ in range(fits):
        yield np.concatenate([groups[i] for i in rng.integers(0, len(groups), len(groups))])


def block_labels(t: np.ndarray, block_s: float, start: float | None = None) -> np.ndarray:
    """The ``block_s`` block of each instant of ``t``, counted from ``start`` (its first)."""
    return np.floor((t - (t[0] if start is None else start)) / block_s).astype(int)


def time_blocks(t: np.ndarray, block_s: float, start: float | None = None) -> list[np.ndarray]:
    """The indices of ``t`` in each ``block_s`` from ``start`` (its first instant)."""
    blocks = block_labels(t, block_s, start)
    return [np.flatnonzero(blocks == b) for b in np.unique(blocks)]


def percentiles(draws: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    """Each key's 2.5 and 97.5 percentiles over the bootstrap draws."""
    if not draws:
        return {}
    return {
        key: (
            float(np.percentile([d[key] for d in draws], 2.5)),
            float(np.percentile([d[key] for d in draws], 97.5)),
        )
        for key in draws[0]
    }
