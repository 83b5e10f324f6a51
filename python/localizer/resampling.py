"""Resampling of a weighted particle set, and when to do it.

Each sampler draws ``n`` indices into the particle set, particle ``i`` being picked
``n * w_i`` times in expectation (unbiased); they differ in variance. Probabilistic Robotics
section 4.3.4 and table 4.4 (the low-variance sampler, here "systematic").
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from localizer.errors import LocalizerError


def effective_sample_size(weights: np.ndarray) -> float:
    """``1 / sum(w_i^2)`` of normalized weights (N,): N for equal weights, 1 for one particle."""
    weights = np.asarray(weights, dtype=float)
    return float(1.0 / np.sum(weights * weights))  # not np.dot: BLAS stalls on oversubscribed cores


def _pick(weights: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Index of the particle whose cumulative-weight interval holds each position in [0, 1)."""
    cumulative = np.cumsum(weights)
    cumulative /= cumulative[-1]  # rounding must not leave positions past the last interval
    return np.minimum(np.searchsorted(cumulative, positions, side="right"), len(weights) - 1)


def multinomial(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` independent draws with probabilities ``weights`` (N,) -> indices (n,)."""
    return _pick(weights, rng.random(n))


def systematic(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Low-variance sampler (Probabilistic Robotics table 4.4): one offset, ``n`` evenly spaced positions."""
    return _pick(weights, (rng.random() + np.arange(n)) / n)


def stratified(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """One independent position in each of ``n`` equal strata of [0, 1)."""
    return _pick(weights, (rng.random(n) + np.arange(n)) / n)


def residual(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``floor(n w_i)`` copies of each particle, the remaining draws multinomial on the residuals."""
    weights = np.asarray(weights, dtype=float)
    copies = np.floor(n * weights).astype(np.intp)
    index = np.repeat(np.arange(len(weights)), copies)
    rest = n - len(index)
    if rest == 0:
        return index
    return np.concatenate([index, multinomial(n * weights - copies, rest, rng)])


RESAMPLERS: dict[str, Callable[[np.ndarray, int, np.random.Generator], np.ndarray]] = {
    "multinomial": multinomial,
    "systematic": systematic,
    "stratified": stratified,
    "residual": residual,
}


def resampler(name: str) -> Callable[[np.ndarray, int, np.random.Generator], np.ndarray]:
    """The sampler called ``name`` (one of :data:`RESAMPLERS`)."""
    try:
        return RESAMPLERS[name]
    except KeyError:
        raise LocalizerError(f"unknown resampler {name!r}; choose one of {sorted(RESAMPLERS)}") from None


def should_resample(ess: float, n: int, threshold: float) -> bool:
    """Resample when ``ess < threshold * n`` (threshold 1.0: on every update but a perfectly even set)."""
    return ess < threshold * n
