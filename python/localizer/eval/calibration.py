"""Learning a sensor model's intrinsic parameters from data by EM (Probabilistic Robotics, Table 6.2).

``learn_intrinsic_parameters`` of the book: given measured ranges and what the map predicts for
them at known poses, alternate between the responsibilities of the mixture's components for
each beam (E-step) and the weights and shapes that maximize the expected log-likelihood under
them (M-step). The log-likelihood never decreases from one iteration to the next.

Two models, each fitted to the density its sensor model evaluates (in metres):

- **beam** (:mod:`localizer.core.sensors.beam`, section 6.3), on measured ranges ``z`` and the
  ranges ``z*`` cast from the poses, both capped at ``z_max`` (the range cap):
  ``p_hit = N(z; z*, sigma_hit^2) / eta`` (``eta``: its mass on ``[0, z_max]``), ``p_short``
  linear ``2 (1 - z/z*) / z*`` or exponential ``lambda e^{-lambda z} / (1 - e^{-lambda z*})``
  on ``[0, z*]`` (eq. 6.7), ``p_rand = 1 / z_max`` on ``[0, z_max)``, and ``p_max`` the point
  mass at ``z_max``: a reading at the cap is a max reading and nothing else (the continuous
  components give it probability zero), the others are hit, short or random.
- **likelihood field** (:mod:`localizer.core.sensors.likelihood_field`, section 6.4), on the
  distance ``d`` of each endpoint to the nearest obstacle (readings at the cap are left out, as
  the model leaves them out): ``z_hit N(d; 0, sigma_hit^2) + z_rand / z_max``, the normalized
  Gaussian density and the uniform over the range that the model's kernel evaluates; when the
  endpoint moves along the beam through a wall, ``d = |z - z*|`` and this is a mixture density
  in the range ``z``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from scipy import optimize, special, stats

from localizer.errors import LocalizerError

#: Fewest beams a fit accepts: a mixture weight estimated from n beams has a standard error of
#: up to 0.5 / sqrt(n), 0.016 at 1000, half the 0.03 a calibration is asked to be within.
MIN_BEAMS = 1000
SHORT_MODELS = ("linear", "exponential")
MAX_ITERATIONS = 1000
#: The fit stops when an iteration raises the log-likelihood by less than this per beam.
TOLERANCE = 1e-10


@dataclass(frozen=True)
class BeamMixture:
    """The beam model's mixture in metres (weights sum to 1).

    Attributes
    ----------
    z_hit, z_short, z_max, z_rand : float
        Mixture weights.
    sigma_hit : float
        Std of the hit Gaussian, metres.
    lambda_short : float
        Rate of the exponential short model, per metre (unused by the linear one).
    short_model : {"linear", "exponential"}
    max_range : float
        ``z_max``, the range cap, metres.
    """

    z_hit: float
    z_short: float
    z_max: float
    z_rand: float
    sigma_hit: float
    lambda_short: float
    short_model: str
    max_range: float

    @property
    def weights(self) -> np.ndarray:
        """(4,): z_hit, z_short, z_max, z_rand."""
        return np.array([self.z_hit, self.z_short, self.z_max, self.z_rand])

    def components(self, measured: np.ndarray, expected: np.ndarray) -> np.ndarray:
        """Each component's density at each beam, shape (4, N): hit, short, max, rand.

        The continuous ones per metre, zero at the cap; ``max`` is 1 at the cap, else 0.
        """
        z = np.asarray(measured, dtype=float)
        z_star = np.asarray(expected, dtype=float)
        cap = self.max_range
        at_max = z >= cap
        sigma = self.sigma_hit
        eta = special.ndtr((cap - z_star) / sigma) - special.ndtr(-z_star / sigma)
        hit = stats.norm.pdf(z, z_star, sigma) / np.maximum(eta, np.finfo(float).tiny)
        short = short_density(z, z_star, self.short_model, self.lambda_short)
        rand = np.full(z.shape, 1.0 / cap)
        continuous = np.where(at_max, 0.0, np.stack([hit, short, rand]))
        return np.stack([continuous[0], continuous[1], at_max.astype(float), continuous[2]])

    def log_likelihood(self, measured: np.ndarray, expected: np.ndarray) -> float:
        """Sum over the beams of the log of the mixture's density (a max reading: its probability)."""
        return float(np.sum(np.log(self.weights @ self.components(measured, expected))))


@dataclass(frozen=True)
class FieldMixture:
    """The likelihood field's mixture over endpoint distances (weights sum to 1).

    Attributes
    ----------
    z_hit, z_rand : float
    sigma_hit : float
        Metres.
    max_range : float
        The range the random readings spread over, metres.
    """

    z_hit: float
    z_rand: float
    sigma_hit: float
    max_range: float

    @property
    def weights(self) -> np.ndarray:
        """(2,): z_hit, z_rand."""
        return np.array([self.z_hit, self.z_rand])

    def components(self, distances: np.ndarray) -> np.ndarray:
        """(2, N): ``N(d; 0, sigma_hit^2)`` and ``1 / max_range``, per metre."""
        d = np.asarray(distances, dtype=float)
        return np.stack([stats.norm.pdf(d, 0.0, self.sigma_hit), np.full(d.shape, 1.0 / self.max_range)])

    def log_likelihood(self, distances: np.ndarray) -> float:
        """Sum over the endpoints of the log of the model's density."""
        return float(np.sum(np.log(self.weights @ self.components(distances))))


@dataclass(frozen=True)
class Fit:
    """The outcome of an EM fit.

    Attributes
    ----------
    mixture : BeamMixture or FieldMixture
        The fitted parameters.
    log_likelihoods : ndarray, shape (I + 1,)
        The log-likelihood of the data before each of the ``I`` iterations and after the last.
    counts : dict of str to float
        Expected number of beams of each component (the responsibilities summed).
    beams : int
        Beams fitted.
    converged : bool
        The log-likelihood settled (within :data:`TOLERANCE` per beam) before
        :data:`MAX_ITERATIONS`.
    """

    mixture: BeamMixture | FieldMixture
    log_likelihoods: np.ndarray
    counts: dict[str, float]
    beams: int
    converged: bool

    @property
    def iterations(self) -> int:
        return len(self.log_likelihoods) - 1

    @property
    def log_likelihood(self) -> float:
        return float(self.log_likelihoods[-1])


def short_density(measured: np.ndarray, expected: np.ndarray, model: str, rate: float) -> np.ndarray:
    """``p_short(z | z*)`` per metre: linear ``2 (1 - z/z*) / z*`` or exponential (rate per metre), on ``[0, z*]``."""
    z, z_star = np.asarray(measured, dtype=float), np.asarray(expected, dtype=float)
    support = (z <= z_star) & (z_star > 0)
    safe = np.where(z_star > 0, z_star, 1.0)
    if model == "linear":
        return np.where(support, 2.0 / safe * (1.0 - z / safe), 0.0)
    return np.where(support, rate * np.exp(-rate * z) / -np.expm1(-rate * safe), 0.0)


def _maximize(objective: Callable[[float], float], closed_form: float, current: float) -> float:
    """The positive value maximizing ``objective``: Brent's search on the log scale around the
    closed-form estimate, never worse than the current value (so that EM stays monotone)."""
    candidates = [current, closed_form]
    centre = np.log(closed_form)
    found = optimize.minimize_scalar(lambda u: -objective(float(np.exp(u))), bounds=(centre - 3.0, centre + 3.0), method="bounded",
                                     options={"xatol": 1e-10})  # fmt: skip
    candidates.append(float(np.exp(found.x)))
    return max(candidates, key=objective)


def _check(name: str, values: np.ndarray, n: int | None = None) -> np.ndarray:
    values = np.asarray(values, dtype=float).reshape(-1)
    if n is not None and len(values) != n:
        raise LocalizerError(f"{name}: {len(values)} values for {n} beams")
    if len(values) < MIN_BEAMS:
        raise LocalizerError(f"too few beams to calibrate: {len(values)}, at least {MIN_BEAMS} are needed (more scans, or all beams)")
    if not np.all(np.isfinite(values)) or np.any(values < 0):
        raise LocalizerError(f"{name} must be finite and >= 0 (leave beams without a reading out)")
    return values


Mixture = TypeVar("Mixture", BeamMixture, FieldMixture)


def _iterate(initial: Mixture, step: Callable[[Mixture], tuple[Mixture, float, np.ndarray]], beams: int,
             max_iterations: int, tolerance: float) -> tuple[Mixture, list[float], np.ndarray, bool]:  # fmt: skip
    """The EM loop: ``step(params) -> (new params, log-likelihood at params, responsibilities)``."""
    params, history = initial, list[float]()
    for _ in range(max_iterations):
        new, ll, resp = step(params)
        if history and ll - history[-1] < tolerance * beams:
            history.append(ll)
            return params, history, resp, True
        history.append(ll)
        params = new
    _, ll, resp = step(params)
    history.append(ll)
    return params, history, resp, False


def fit_beam(
    measured: np.ndarray,
    expected: np.ndarray,
    max_range: float,
    short_model: str = "exponential",
    *,
    max_iterations: int = MAX_ITERATIONS,
    tolerance: float = TOLERANCE,
) -> Fit:
    """Fit the beam model's mixture to beams by EM (Probabilistic Robotics Table 6.2).

    Parameters
    ----------
    measured : array_like, shape (N,)
        Readings, metres, in ``[0, max_range]`` (larger ones are max readings too).
    expected : array_like, shape (N,)
        The ranges cast at the beams' poses, metres, capped at ``max_range``.
    max_range : float
        ``z_max``, metres.
    short_model : {"linear", "exponential"}
        The short-reading model fitted; the exponential one also fits ``lambda_short``.

    Returns
    -------
    Fit
        With a :class:`BeamMixture`.

    Raises
    ------
    LocalizerError
        For fewer than :data:`MIN_BEAMS` beams, non-finite or negative values, or a bad model name.
    """
    if short_model not in SHORT_MODELS:
        raise LocalizerError(f"short_model must be one of {list(SHORT_MODELS)}, got {short_model!r}")
    if not (np.isfinite(max_range) and max_range > 0):
        raise LocalizerError(f"max_range must be finite and > 0 metres, got {max_range}")
    z = np.minimum(_check("measured ranges", measured), max_range)
    z_star = np.minimum(_check("expected ranges", expected, len(z)), max_range)
    at_max = z >= max_range
    if at_max.all():
        raise LocalizerError("every reading is a max-range reading: nothing to fit the hit model to")
    residual = (z - z_star)[~at_max]
    spread = 1.4826 * np.median(np.abs(residual - np.median(residual)))  # robust to the outliers
    sigma0 = max(spread, 1e-3 * float(np.std(residual)), 1e-9 * max_range)
    shorter = z[~at_max & (z < z_star - 3 * sigma0)]
    lambda0 = 1.0 / max(float(np.mean(shorter)) if shorter.size else max_range / 2, 1e-6 * max_range)
    share_max = float(at_max.mean())
    initial = BeamMixture(0.7 * (1 - share_max), 0.15 * (1 - share_max), share_max, 0.15 * (1 - share_max),
                          sigma0, lambda0, short_model, float(max_range))  # fmt: skip
    residual_sq = (z - z_star) ** 2

    def step(mixture: BeamMixture) -> tuple[BeamMixture, float, np.ndarray]:
        weighted = mixture.weights[:, None] * mixture.components(z, z_star)
        total = weighted.sum(axis=0)
        resp = weighted / total
        e_hit, e_short = resp[0], resp[1]
        weights = resp.mean(axis=1)

        def hit_objective(sigma: float) -> float:
            eta = special.ndtr((max_range - z_star) / sigma) - special.ndtr(-z_star / sigma)
            return float(np.sum(e_hit * (-np.log(sigma) - residual_sq / (2 * sigma**2) - np.log(np.maximum(eta, 1e-300)))))

        sigma = mixture.sigma_hit
        if e_hit.sum() > 0:
            sigma = _maximize(hit_objective, max(np.sqrt(np.sum(e_hit * residual_sq) / e_hit.sum()), 1e-12), sigma)
        rate = mixture.lambda_short
        if short_model == "exponential" and e_short.sum() > 0:
            def short_objective(lam: float) -> float:
                return float(np.sum(e_short * np.log(np.maximum(short_density(z, z_star, "exponential", lam), 1e-300))))

            rate = _maximize(short_objective, e_short.sum() / max(np.sum(e_short * z), 1e-12), rate)
        z_hit, z_short, z_max, z_rand = (float(w) for w in weights)
        new = BeamMixture(z_hit, z_short, z_max, z_rand, sigma, rate, short_model, float(max_range))
        return new, float(np.sum(np.log(total))), resp

    mixture, history, resp, converged = _iterate(initial, step, len(z), max_iterations, tolerance)
    counts = dict(zip(("hit", "short", "max", "rand"), (float(c) for c in resp.sum(axis=1))))
    return Fit(mixture, np.asarray(history), counts, len(z), converged)


def fit_likelihood_field(
    distances: np.ndarray,
    max_range: float,
    *,
    max_iterations: int = MAX_ITERATIONS,
    tolerance: float = TOLERANCE,
) -> Fit:
    """Fit the likelihood field's ``z_hit``, ``z_rand`` and ``sigma_hit`` by EM.

    Parameters
    ----------
    distances : array_like, shape (N,)
        Distance of each beam's endpoint to the nearest obstacle, metres, as the model's field
        gives it (capped at its ``max_dist``); beams at the range cap left out.
    max_range : float
        The range cap, metres: ``z_rand`` is spread over ``[0, max_range]``.

    Returns
    -------
    Fit
        With a :class:`FieldMixture`.

    Raises
    ------
    LocalizerError
        For fewer than :data:`MIN_BEAMS` endpoints, non-finite or negative distances, or
        distances that are all zero (no spread to fit ``sigma_hit`` to).
    """
    if not (np.isfinite(max_range) and max_range > 0):
        raise LocalizerError(f"max_range must be finite and > 0 metres, got {max_range}")
    d = _check("distances", distances)
    d_sq = d**2
    if not np.any(d > 0):
        raise LocalizerError("every endpoint is on an obstacle (all distances 0): sigma_hit cannot be fitted")
    sigma0 = float(np.sqrt(np.median(d_sq))) or float(np.sqrt(d_sq.mean()))

    def step(mixture: FieldMixture) -> tuple[FieldMixture, float, np.ndarray]:
        weighted = mixture.weights[:, None] * mixture.components(d)
        total = weighted.sum(axis=0)
        resp = weighted / total
        e_hit = resp[0]
        # The normal density's own maximizer: the responsibility-weighted mean square distance.
        sigma = float(np.sqrt(np.sum(e_hit * d_sq) / e_hit.sum())) if e_hit.sum() > 0 else mixture.sigma_hit
        weights = resp.mean(axis=1)
        return FieldMixture(float(weights[0]), float(weights[1]), max(sigma, 1e-12), float(max_range)), float(np.sum(np.log(total))), resp

    mixture, history, resp, converged = _iterate(FieldMixture(0.8, 0.2, sigma0, float(max_range)), step, len(d), max_iterations, tolerance)
    counts = {"hit": float(resp[0].sum()), "rand": float(resp[1].sum())}
    return Fit(mixture, np.asarray(history), counts, len(d), converged)
