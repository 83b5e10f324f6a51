"""Resampling of a weighted particle set: the samplers, when to resample, how many, what to keep.

Each sampler draws ``n`` indices into the particle set, particle ``i`` being picked
``n * w_i`` times in expectation (unbiased); they differ in variance. Probabilistic Robotics
section 4.3.4 and table 4.4 (the low-variance sampler, here "systematic"). KLD-sampling
(:func:`kld_count`, Fox 2003) sizes the new set; the kept modes (``keep_modes``) keep light
clusters alive. The filter runs all of it in C++ (``rangelib.FilterCore.resample``); the
functions here are the same C++ on arrays, seeded from a numpy generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

import rangelib
from localizer.core.params import Params, failed, param
from localizer.errors import LocalizerError


def _key(rng: np.random.Generator) -> int:
    """A seed for the counter-based generator, drawn from ``rng``."""
    return int(rng.integers(2**63))


def _sampler(name: str) -> Sampler:
    def sample(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
        return rangelib.draw(name, np.asarray(weights, dtype=float), int(n), seed=_key(rng), stream=0, threads=1)

    sample.__name__ = name
    sample.__doc__ = f"``n`` indices (n,) drawn by the {name} sampler from ``weights`` (N,), in C++."
    return sample


Sampler = Callable[[np.ndarray, int, np.random.Generator], np.ndarray]

#: The samplers (``rangelib.draw``): a position ``p`` in [0, 1) picks the first particle whose
#: normalized cumulative weight exceeds ``p``. "multinomial": ``n`` independent positions;
#: "systematic" (low variance, table 4.4): ``(u + i) / n`` for one offset ``u``; "stratified":
#: ``(u_i + i) / n``; "residual": ``floor(n w_i)`` copies of each particle, the rest multinomial
#: on the remainders.
RESAMPLERS: dict[str, Sampler] = {name: _sampler(name) for name in ("multinomial", "systematic", "stratified", "residual")}


def draw_counts(name: str, weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """How many times a draw of ``n`` by the sampler ``name`` picks each particle, (N,) int.

    The same draw as ``resampler(name)(weights, n, rng)``, without forming its ``n`` indices
    where the sampler allows (systematic: O(N) for any ``n``).
    """
    return rangelib.draw_counts(resampler(name).__name__, np.asarray(weights, dtype=float), int(n), seed=_key(rng),
                                stream=0, threads=1)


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


def kld_count(particles: np.ndarray, cells: tuple[float, float], epsilon: float, z: float, low: int, high: int) -> int:
    """Particles KLD-sampling wants for a cloud like ``particles`` (N, 3) (Fox 2003).

    With ``k`` occupied bins (the cluster buckets of ``cells`` = (metres, radians),
    ``rangelib.occupied_buckets``), the count that bounds the K-L distance by ``epsilon`` with the
    probability whose upper standard normal quantile is ``z``, clipped to ``[low, high]``.
    The filter counts the bins of its draws in C++ (``FilterCore.kld_count``).
    """
    bins = rangelib.occupied_buckets(np.asarray(particles, dtype=float), cells[0], cells[1], threads=1)
    return int(rangelib.kld_particles(bins, epsilon, z, low, high))
