"""Resampling of a weighted particle set: the samplers, when to resample, how many, what to keep.

Each sampler draws ``n`` indices into the particle set, particle ``i`` being picked
``n * w_i`` times in expectation (unbiased); they differ in variance. Probabilistic Robotics
section 4.3.4 and table 4.4 (the low-variance sampler, here "systematic"). KLD-sampling
(:func:`kld_count`, Fox 2003) sizes the new set; :func:`keep_modes` keeps light clusters alive.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from localizer.core.estimate import bucket_indices, cluster_labels
from localizer.core.params import Params, failed, param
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


Sampler = Callable[[np.ndarray, int, np.random.Generator], np.ndarray]

RESAMPLERS: dict[str, Sampler] = {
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


def resampler(name: str) -> Sampler:
    """The sampler called ``name`` (one of :data:`RESAMPLERS`)."""
    try:
        return RESAMPLERS[name]
    except KeyError:
        raise LocalizerError(f"unknown resampler {name!r}; choose one of {sorted(RESAMPLERS)}") from None


def should_resample(ess: float, n: int, threshold: float) -> bool:
    """Resample when ``ess < threshold * n`` (threshold 1.0: on every update but a perfectly even set)."""
    return ess < threshold * n


@dataclass(frozen=True)
class ResamplingParams(Params):
    """When to resample, KLD-sampling's bound, and the clusters that resampling keeps alive."""

    section = "resampling"

    threshold: float = param(0.5, "resample when ESS < threshold * N (1.0 = always)")
    kld_epsilon: float = param(0.05, "KLD-sampling: bound on the K-L distance to the true posterior")
    kld_z: float = param(2.33, "KLD-sampling: upper standard normal quantile of the bound (2.33 = 99%)")
    keep_modes: int = param(16, "resampling keeps this many of the heaviest clusters alive, however light (0 = off)")
    mode_particles: int = param(100, "... with at least this many particles each (at most particles / keep_modes), weighted by the cluster's share")
    mode_log_floor: float = param(100.0, "... while a cluster's log weight is within this of the heaviest's")

    def problems(self) -> list[str]:
        return failed(
            (0.0 <= self.threshold <= 1.0, "threshold must be in [0, 1]"),
            (self.kld_epsilon > 0 and self.kld_z > 0, "kld_epsilon and kld_z must be > 0"),
            (self.keep_modes >= 0, "keep_modes must be >= 0"),
            (self.mode_particles >= 1, "mode_particles must be >= 1"),
            (self.mode_log_floor > 0, "mode_log_floor must be > 0"),
        )


def kld_count(particles: np.ndarray, cells: tuple[float, float, float], epsilon: float, z: float, low: int, high: int) -> int:
    """Particles KLD-sampling wants for a cloud like ``particles`` (N, 3) (Fox 2003).

    With ``k`` occupied bins of ``cells`` (x metres, y metres, heading radians), the count that
    bounds the K-L distance by ``epsilon`` with the probability whose upper standard normal
    quantile is ``z``, clipped to ``[low, high]``.
    """
    x, y, t = (bucket_indices(particles[:, axis], size) for axis, size in enumerate(cells))
    k = len(np.unique((x * (int(y.max()) + 1) + y) * (int(t.max()) + 1) + t))
    if k <= 1:
        return low
    a = 2.0 / (9.0 * (k - 1))
    wanted = (k - 1) / (2.0 * epsilon) * (1.0 - a + np.sqrt(a) * z) ** 3
    return int(np.clip(np.ceil(wanted), low, high))


def keep_modes(
    particles: np.ndarray,
    weights: np.ndarray,
    indices: np.ndarray,
    cells: tuple[float, float],
    params: ResamplingParams,
    particles_wanted: int,
    sample: Sampler,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Top up light clusters that a resampling draw ``indices`` (M,) left nearly empty.

    Of the ``keep_modes`` heaviest clusters (:func:`cluster_labels` with bucket ``cells`` =
    (metres, radians)) of ``particles`` (N, 3) with normalized ``weights`` (N,) within
    ``mode_log_floor`` of the heaviest in log weight, each gets at least ``mode_particles``
    particles (at most ``particles_wanted / keep_modes``: the kept clusters together never take
    more than the configured count), drawn from its own members with ``sample``; every cluster's
    particles then share its weight equally, so the cloud still represents the same
    distribution (importance weights) while a hypothesis the recent scans disfavour survives
    until later scans decide (clustered particle filtering, Milstein et al. 2002). Returns the
    indices and their normalized weights, or the indices and None (uniform) when nothing was
    added.
    """
    labels = cluster_labels(particles, *cells)
    mass = np.bincount(labels, weights=weights)
    heaviest = np.argsort(mass)[::-1][: params.keep_modes]
    with np.errstate(divide="ignore"):
        heaviest = heaviest[np.log(mass[heaviest]) >= np.log(mass[heaviest[0]]) - params.mode_log_floor]
    drawn = np.bincount(labels[indices], minlength=len(mass))
    extra = []
    for cluster in heaviest:
        missing = min(params.mode_particles, particles_wanted // params.keep_modes) - drawn[cluster]
        if missing > 0:
            members = np.flatnonzero(labels == cluster)
            extra.append(members[sample(weights[members] / mass[cluster], missing, rng)])
    if not extra:
        return indices, None
    indices = np.concatenate([indices, *extra])
    owner = labels[indices]
    kept = mass[owner] / np.bincount(owner, minlength=len(mass))[owner]
    return indices, kept / kept.sum()
