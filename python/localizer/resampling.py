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


def _cumulative(weights: np.ndarray) -> np.ndarray:
    """Normalized cumulative weights (N,), the last exactly 1."""
    cumulative = np.cumsum(weights)
    cumulative /= cumulative[-1]  # rounding must not leave positions past the last interval
    return cumulative


def _pick(weights: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Index of the particle whose cumulative-weight interval holds each position in [0, 1)."""
    return np.minimum(np.searchsorted(_cumulative(weights), positions, side="right"), len(weights) - 1)


def _counts(below: np.ndarray, n: int) -> np.ndarray:
    """Positions in each particle's interval, of ``n`` sorted positions of which ``below[j]``
    lie below the end of particle j's interval."""
    counts = np.diff(below, prepend=0)
    counts[-1] += n - below[-1]  # positions past the last interval (rounding) go to the last
    return counts


def _repeat(below: np.ndarray, n: int) -> np.ndarray:
    """:func:`_pick` of ``n`` sorted positions (see :func:`_counts`)."""
    return np.repeat(np.arange(len(below)), _counts(below, n))


def multinomial(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` independent draws with probabilities ``weights`` (N,) -> indices (n,)."""
    return _pick(weights, rng.random(n))


def systematic(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Low-variance sampler (Probabilistic Robotics table 4.4): one offset, ``n`` evenly spaced positions."""
    return _repeat(_systematic_below(weights, n, rng), n)


def _systematic_below(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """For :func:`_repeat`: how many systematic positions ``(u + i) / n`` lie below each
    cumulative weight ``c``, without forming them: ``ceil(c n - u)``, corrected against the
    positions as they would round, so that the draw is :func:`_pick`'s exactly, in O(N) rather
    than O(n log N) (a 40x KLD draw of 400,000 positions over 10,000 particles took 9 ms).
    """
    u = rng.random()
    cumulative = _cumulative(weights)

    def position(i: np.ndarray) -> np.ndarray:  # position i as _pick's would round
        return (u + i.astype(float)) / n

    below = np.clip(np.ceil(cumulative * n - u), 0, n).astype(np.int64)
    while True:  # at most a step or two: the estimate is off by rounding only
        down = (below > 0) & (position(below - 1) >= cumulative)
        up = (below < n) & (position(below) < cumulative)
        if not (down.any() or up.any()):
            return below
        below += up.astype(np.int64) - down


def stratified(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """One independent position in each of ``n`` equal strata of [0, 1)."""
    positions = (rng.random(n) + np.arange(n)) / n  # sorted: located by a search per particle
    return _repeat(np.searchsorted(positions, _cumulative(weights), side="left"), n)


def residual(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``floor(n w_i)`` copies of each particle, the remaining draws multinomial on the residuals."""
    weights = np.asarray(weights, dtype=float)
    weights = weights / weights.sum()  # any positive scale, as the others take (copies need shares)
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


def draw_counts(name: str, weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """How many times a draw of ``n`` by the sampler ``name`` picks each particle, (N,) int.

    The same draw as ``resampler(name)(weights, n, rng)``, without forming its ``n`` indices
    where the sampler allows (systematic: O(N) for any ``n``).
    """
    if name == "systematic":
        return _counts(_systematic_below(weights, n, rng), n)
    return np.bincount(resampler(name)(weights, n, rng), minlength=len(weights))


def resampler(name: str) -> Callable[[np.ndarray, int, np.random.Generator], np.ndarray]:
    """The sampler called ``name`` (one of :data:`RESAMPLERS`)."""
    try:
        return RESAMPLERS[name]
    except KeyError:
        raise LocalizerError(f"unknown resampler {name!r}; choose one of {sorted(RESAMPLERS)}") from None


def should_resample(ess: float, n: int, threshold: float) -> bool:
    """Resample when ``ess < threshold * n`` (threshold 1.0: on every update but a perfectly even set)."""
    return ess < threshold * n
