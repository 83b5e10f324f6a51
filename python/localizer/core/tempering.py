"""Likelihood tempering: a scan never leaves fewer than ``ess_fraction * N`` effective particles.

A sensor model that is sharp against the spacing of the particles (a global cloud of 200,000 poses
over a building, a hit width of 10 cm) weighs the first scan by which particle happened to fall
nearest a place that fits: the weights collapse onto a few particles, and a map that misfits the
scans, or two places that look alike, then decide the answer before the robot has moved (the
overconfident sensor model, Probabilistic Robotics sections 6.3 and 8.3). Sequential Monte Carlo
meets the same problem with adaptive tempering (annealed importance sampling, Neal 2001; the
annealed particle filter, Deutscher et al. 2000; the exponent chosen by the ESS, Jasra et al.
2011): weigh by ``L^beta`` with ``beta`` in (0, 1] the largest that keeps the conditional effective
sample size

    CESS(beta) = N (sum_i w_i L_i^beta)^2 / sum_i w_i L_i^(2 beta)      (weights w normalised)

at or above ``ess_fraction * N`` (Zhou, Johansen and Aston 2016; it is the ESS when the weights
before were uniform, as after a resampling without kept modes). ``beta`` is 1 whenever the full
likelihood allows it, so an update that does not degenerate the cloud is unchanged.

The remaining ``L^(1 - beta)`` is not carried over: ``beta`` starts at 1 again on every scan, and the
next scans, taken from other poses as the robot moves, bring that evidence again. The filter is
then slower to commit than exact Bayes while it is spread (a few more scans), and never faster.

When it applies (``while_spread``): only while KLD-sampling keeps more particles than the tracking
count ``particles``, i.e. while the posterior covers more bins than a tracking cloud (a global
start, a kidnapped robot's search). A tracking cloud that the motion noise spreads wider than one
scan's likelihood (as in heading on a sharp beam model) would otherwise be tempered on every
update, its evidence discarded scan after scan: measured on the simulation table, that doubled
the tracking errors (BENCHMARKS.md, "Tempering the likelihood while the cloud is spread"). A filter
of a fixed particle count (``initial_particles_factor`` 1) is never spread by this test; set
``while_spread: false`` to temper it on every update.

``CESS(beta)`` does not increase with ``beta`` (its log is ``2 K(beta) - K(2 beta)`` for the convex
cumulant ``K(beta) = log sum_i w_i L_i^beta``), and with ``D`` the spread of the finite
log-likelihoods, ``CESS >= N e^(-beta D)``: ``beta = -log(ess_fraction) / D`` always qualifies, so the
search brackets ``log beta`` between that and 0 and bisects it to a relative ``tolerance``, keeping
the qualifying side (a dozen evaluations of ``N`` exponentials; by hand, since importing
``scipy.optimize`` for a root finder took longer, 0.37 s, than all the searches of a log).
Particles of zero likelihood (``-inf`` or NaN, which the weighing counts as zero) keep it at any
``beta``; the target is then ``ess_fraction`` of what the others can keep
(``CESS -> N m`` as ``beta -> 0``, ``m`` their share of the weight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from localizer.core.params import Params, failed, param


@dataclass(frozen=True)
class TemperingParams(Params):
    """When and how much a scan's likelihood is tempered (``L^beta``, beta in (0, 1])."""

    section = "tempering"

    enabled: bool = param(True, "temper a measurement whose full likelihood would leave fewer than ess_fraction * N effective particles")
    ess_fraction: float = param(0.5, "tau in (0, 1): a tempered update keeps a conditional ESS of at least tau * N particles")
    while_spread: bool = param(True, "only while the cloud is spread: KLD-sampling keeps more than `particles` (false: on every update)")
    tolerance: float = param(0.01, "relative precision of the exponent beta, in (0, 1): the largest qualifying beta within 1 + tolerance")

    def problems(self) -> list[str]:
        return failed(
            (0.0 < self.ess_fraction < 1.0, "ess_fraction must be in (0, 1)"),
            (0.0 < self.tolerance < 1.0, "tolerance must be in (0, 1)"),
        )

    def exponent(self, log_likelihoods: np.ndarray, weights: np.ndarray) -> float:
        """The exponent ``beta`` for one measurement (1 when the full likelihood keeps the ESS).

        Parameters
        ----------
        log_likelihoods : ndarray, shape (N,)
            Each particle's log-likelihood of the measurement (``-inf`` or NaN: zero likelihood).
        weights : ndarray, shape (N,)
            The particles' normalised weights before it.

        Returns
        -------
        float
            The largest ``beta`` in (0, 1] (within ``tolerance``) with ``CESS(beta) >= ess_fraction * N``
            times the weight of the particles of positive likelihood (for uniform weights: at least
            ``ess_fraction`` times their count).
        """
        usable = _usable(log_likelihoods, weights)
        if usable is None:
            return 1.0
        shifted, w, _ = usable
        spread = -float(shifted.min())
        # log(CESS / (mass N)) - log(tau): positive at beta -> 0, where CESS -> mass N.
        bound = math.log(self.ess_fraction) + math.log(float(w.sum()))

        def excess(log_beta: float) -> float:
            # shifted <= 0 with a 0 of positive weight: the sums lie in (0, w.sum()], no logsumexp needed.
            e = np.exp(math.exp(log_beta) * shifted)
            return 2.0 * math.log(float(w @ e)) - math.log(float(w @ (e * e))) - bound

        if spread == 0.0 or excess(0.0) >= 0.0:
            return 1.0
        low = math.log(-math.log(self.ess_fraction) / spread)
        if low >= 0.0:
            return 1.0
        if excess(low) <= 0.0:  # the bound itself, to rounding
            return math.exp(low)
        good, bad = low, 0.0  # excess(good) > 0 >= excess(bad)
        while bad - good > math.log1p(self.tolerance):
            middle = 0.5 * (good + bad)
            good, bad = (middle, bad) if excess(middle) > 0.0 else (good, middle)
        return math.exp(good)

    def temper(self, log_likelihoods: np.ndarray, weights: np.ndarray, spread: bool = True) -> float:
        """Scale ``log_likelihoods`` (N,) by :meth:`exponent` in place; returns the exponent.

        ``spread``: whether the cloud is spread (more particles than the tracking count), which
        ``while_spread`` requires. An exponent of 1 leaves the array untouched (bit for bit).
        """
        applies = self.enabled and (spread or not self.while_spread)
        beta = self.exponent(log_likelihoods, weights) if applies else 1.0
        if beta < 1.0:
            log_likelihoods *= beta
        return beta


def _usable(log_likelihoods: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The particles of positive weight and likelihood: their log-likelihoods less the largest
    (all <= 0), their weights, and that largest; None when there is none."""
    usable = np.isfinite(log_likelihoods) & (weights > 0)
    if not usable.any():
        return None
    x = log_likelihoods[usable]
    top = float(x.max())
    return x - top, weights[usable], top


def weighted_log_mean(log_likelihoods: np.ndarray, weights: np.ndarray) -> float | None:
    """``log sum_i w_i L_i``: the log of the weighted mean likelihood (N,) of normalised weights
    (N,); ``-inf`` or NaN log-likelihoods count as zero likelihood. None when every weighted
    likelihood is zero (as ``FilterCore.weigh`` says)."""
    usable = _usable(log_likelihoods, weights)
    if usable is None:
        return None
    shifted, w, top = usable
    return top + math.log(float(w @ np.exp(shifted)))
