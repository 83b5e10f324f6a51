"""EM of the sensor models' mixtures (localizer.eval.calibration) on samples drawn from the mixtures themselves."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.eval.calibration import fit_beam, fit_likelihood_field

CAP = 10.0


def beam_draws(n, weights, sigma, rate, short_model, rng, cap=CAP):
    """Readings from the beam mixture (PR section 6.3) at expected ranges spread over [0.5, cap], some at the cap."""
    expected = np.minimum(rng.uniform(0.5, 1.2 * cap, n), cap)
    kind = rng.choice(4, size=n, p=weights)
    z = expected + sigma * rng.standard_normal(n)
    outside = (z < 0) | (z >= cap)
    while np.any(outside & (kind == 0)):  # the hit Gaussian truncated to [0, cap)
        redo = outside & (kind == 0)
        z[redo] = expected[redo] + sigma * rng.standard_normal(redo.sum())
        outside = (z < 0) | (z >= cap)
    if short_model == "exponential":  # inverse CDF of the truncated exponential on [0, z*]
        short = -np.log1p(rng.random(n) * np.expm1(-rate * expected)) / rate
    else:
        short = expected * (1 - np.sqrt(rng.random(n)))
    z = np.where(kind == 1, short, z)
    z = np.where(kind == 2, cap, z)
    z = np.where(kind == 3, rng.uniform(0, cap, n), z)
    return z, expected


@pytest.mark.parametrize(
    "weights, sigma, rate, short_model",
    [([0.7, 0.15, 0.05, 0.10], 0.05, 0.8, "exponential"), ([0.85, 0.05, 0.02, 0.08], 0.2, 0.3, "exponential"),
     ([0.75, 0.12, 0.03, 0.10], 0.03, None, "linear")],
)
def test_beam_em_recovers_the_mixture_it_was_drawn_from(weights, sigma, rate, short_model):
    z, expected = beam_draws(40_000, weights, sigma, rate, short_model, np.random.default_rng(7))
    fit = fit_beam(z, expected, CAP, short_model)
    m = fit.mixture
    np.testing.assert_allclose(m.weights, weights, atol=0.01)
    assert m.sigma_hit == pytest.approx(sigma, rel=0.03)
    if rate is not None:
        assert m.lambda_short == pytest.approx(rate, rel=0.1)
    assert fit.converged and fit.beams == 40_000
    assert sum(fit.counts.values()) == pytest.approx(40_000)
    # A reading at the cap is a max reading, nothing else: z_max is their share.
    assert m.z_max == pytest.approx(np.mean(z >= CAP), abs=1e-9)


def test_beam_em_log_likelihood_never_decreases():
    z, expected = beam_draws(20_000, [0.6, 0.2, 0.05, 0.15], 0.1, 0.5, "exponential", np.random.default_rng(3))
    for model in ("exponential", "linear"):
        fit = fit_beam(z, expected, CAP, model)
        steps = np.diff(fit.log_likelihoods)
        assert fit.iterations >= 3
        assert np.all(steps >= -1e-9 * abs(fit.log_likelihood))
        assert fit.log_likelihood == pytest.approx(fit.mixture.log_likelihood(z, expected))
    # The exponential model fits exponential short readings better than the linear one.
    assert fit_beam(z, expected, CAP, "exponential").log_likelihood > fit.log_likelihood


def field_draws(n, z_hit, sigma, rng, cap=CAP, max_dist=2.0):
    """Endpoint distances of a beam through a wall at z*: hits z* + N(0, sigma), random readings uniform
    on [0, cap]; the distance |z - z*| capped at max_dist (the model's density in the range)."""
    expected = rng.uniform(1.0, cap - 1.0, n)
    z = np.where(rng.random(n) < z_hit, expected + sigma * rng.standard_normal(n), rng.uniform(0, cap, n))
    return np.minimum(np.abs(z - expected), max_dist)


@pytest.mark.parametrize("z_hit, sigma", [(0.9, 0.05), (0.7, 0.2)])
def test_field_em_recovers_the_mixture_it_was_drawn_from(z_hit, sigma):
    d = field_draws(40_000, z_hit, sigma, np.random.default_rng(11))
    fit = fit_likelihood_field(d, CAP)
    m = fit.mixture
    assert m.z_hit == pytest.approx(z_hit, abs=0.01) and m.z_rand == pytest.approx(1 - z_hit, abs=0.01)
    assert m.sigma_hit == pytest.approx(sigma, rel=0.03)
    assert np.all(np.diff(fit.log_likelihoods) >= -1e-9 * abs(fit.log_likelihood))
    assert fit.log_likelihood == pytest.approx(m.log_likelihood(d))


def test_too_few_beams_is_a_clear_error():
    z, expected = beam_draws(500, [0.7, 0.1, 0.1, 0.1], 0.05, 0.5, "linear", np.random.default_rng(0))
    with pytest.raises(LocalizerError, match="too few beams.*500"):
        fit_beam(z, expected, CAP, "linear")
    with pytest.raises(LocalizerError, match="too few beams"):
        fit_likelihood_field(np.abs(z[:20] - expected[:20]), CAP)


def test_bad_input_is_a_clear_error():
    rng = np.random.default_rng(1)
    z, expected = beam_draws(2000, [0.7, 0.1, 0.1, 0.1], 0.05, 0.5, "linear", rng)
    with pytest.raises(LocalizerError, match="1999 values for 2000 beams"):
        fit_beam(z, expected[:-1], CAP)
    bad = z.copy()
    bad[5] = np.nan
    with pytest.raises(LocalizerError, match="finite"):
        fit_beam(bad, expected, CAP)
    with pytest.raises(LocalizerError, match="short_model"):
        fit_beam(z, expected, CAP, "quadratic")
    with pytest.raises(LocalizerError, match="max-range"):
        fit_beam(np.full(2000, CAP), expected, CAP)
    with pytest.raises(LocalizerError, match="all distances 0"):
        fit_likelihood_field(np.zeros(2000), CAP)
    with pytest.raises(LocalizerError, match="max_range"):
        fit_likelihood_field(np.ones(2000), 0.0)
