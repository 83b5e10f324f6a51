"""Augmented MCL's recovery rule (Probabilistic Robotics, table 8.3): when to inject random particles.

The filter keeps a long-term and a short-term average of how well its particles explain the
scans, ``w_slow += alpha_slow (w_avg - w_slow)`` and ``w_fast += alpha_fast (w_avg - w_fast)``,
and replaces each resampled particle by a random free-space pose with probability
``max(0, 1 - w_fast / w_slow)``: zero while the fit is steady, rising when the fit of the last
few scans drops below the long-run level (a kidnapped or lost robot).

The scale of ``w_avg``. The filter's weights are scan likelihoods, products of ``K`` beam
likelihoods raised to the ``squash`` exponent, kept as logs. Their mean over particles swings by
a factor e^10 from scan to scan on a robot that tracks to 2 cm (on a simulated Wean drive, 60
beams, squash 1/2.2: log mean -86 to -98 within 15 s; a scan of near walls fits better than one
down a corridor), so a ratio of averages of it would inject on almost every scan, and how much
would depend on ``K`` and the squash. ``w_avg`` here is therefore the *per-beam* likelihood of
the particles' weighted mean, ``exp(log(mean scan likelihood) / (squash K))``: the geometric
mean over beams of one reading's likelihood (1 / table cell), as in AMCL, whose weights are sums
over beams, not products. On that drive it is e^-3.2 to e^-3.5 while tracking and e^-3.6 to
e^-4.7 after a kidnap, whatever ``K`` and the squash.

Both averages start at the first scan's value (the book starts them at 0, which keeps
``w_slow`` below the tracking level for ~1 / ``alpha_slow`` updates), and are not reset after an
injection (AMCL resets them, which stops the search after one try if that try fails).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from localizer.core.params import Params, param


@dataclass(frozen=True)
class RecoveryParams(Params):
    """Augmented MCL's two rates (AMCL recovery_alpha_slow / recovery_alpha_fast).

    Rates of the long- and short-term averages, per sensor update, in [0, 1]; the rule injects
    only when ``0 < alpha_slow < alpha_fast``.
    """

    section = "recovery"

    alpha_slow: float = param(0.0, "rate of the long-term likelihood average, 0 = no injection")
    alpha_fast: float = param(0.0, "rate of the short-term likelihood average, 0 = no injection")

    def problems(self) -> list[str]:
        ok = 0 <= self.alpha_slow <= 1 and 0 <= self.alpha_fast <= 1
        return [] if ok else ["alpha_slow and alpha_fast must be in [0, 1]"]


@dataclass
class RecoveryRule:
    """The two likelihood averages and the injection probability they give.

    Attributes
    ----------
    params : RecoveryParams
    w_slow, w_fast : float or None
        The averages of the per-beam likelihood (1 / table cell), None before the first scan.
    """

    params: RecoveryParams
    w_slow: float | None = None
    w_fast: float | None = None

    @property
    def enabled(self) -> bool:
        """Whether the rule ever injects (both rates set, fast above slow)."""
        return 0 < self.params.alpha_slow < self.params.alpha_fast

    def observe(self, log_mean_likelihood: float, beams: int, squash: float) -> None:
        """Move both averages toward one scan's per-beam likelihood.

        Parameters
        ----------
        log_mean_likelihood : float
            Log of the weighted mean over particles of the (squashed) scan likelihood.
        beams : int
            Readings the scan likelihood is a product of; a scan with none is ignored.
        squash : float
            The exponent on each beam's likelihood.
        """
        if beams <= 0 or not np.isfinite(log_mean_likelihood):
            return
        w_avg = float(np.exp(log_mean_likelihood / (squash * beams)))
        if self.w_slow is None or self.w_fast is None:
            self.w_slow = self.w_fast = w_avg
            return
        self.w_slow += self.params.alpha_slow * (w_avg - self.w_slow)
        self.w_fast += self.params.alpha_fast * (w_avg - self.w_fast)

    @property
    def injection_probability(self) -> float:
        """``max(0, 1 - w_fast / w_slow)``: the share of random particles at the next resampling."""
        if not self.enabled or self.w_slow is None or self.w_fast is None:
            return 0.0
        return max(0.0, 1.0 - self.w_fast / self.w_slow)

    def inject(self, particles: np.ndarray, random_poses: Callable[[int], np.ndarray], rng: np.random.Generator) -> np.ndarray:
        """Replace an :attr:`injection_probability` share of ``particles`` (M, 3) by random poses, in place.

        Each particle is replaced independently (a binomial count of them); ``random_poses(k)``
        gives ``k`` poses (k, 3). Returns the indices replaced.
        """
        count = int(rng.binomial(len(particles), self.injection_probability))
        if not count:
            return np.zeros(0, dtype=np.intp)
        replaced = rng.choice(len(particles), count, replace=False)
        particles[replaced] = random_poses(count)
        return replaced
