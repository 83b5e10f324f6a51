"""Each resampler (C++, rangelib.draw) is unbiased and exact; the resampling rule."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.errors import LocalizerError
import rangelib
from localizer.core.resampling import RESAMPLERS, draw_counts, kld_count, resampler, should_resample

WEIGHTS = np.array([0.3, 0.05, 0.0, 0.15, 0.25, 0.01, 0.04, 0.2])


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_counts_proportional_to_weights(name):
    sample = resampler(name)
    rng = np.random.default_rng(11)
    n, repeats = 20, 4000
    counts = np.zeros(len(WEIGHTS))
    for _ in range(repeats):
        index = sample(WEIGHTS, n, rng)
        assert index.shape == (n,) and index.min() >= 0 and index.max() < len(WEIGHTS)
        counts += np.bincount(index, minlength=len(WEIGHTS))
    mean = counts / repeats
    # Five standard errors of the multinomial (the largest variance of the four).
    bound = 5 * np.sqrt(n * WEIGHTS * (1 - WEIGHTS) / repeats) + 1e-12
    assert np.all(np.abs(mean - n * WEIGHTS) <= bound), (mean, n * WEIGHTS)
    assert counts[2] == 0  # a zero weight is never drawn


@pytest.mark.parametrize("name", ["systematic", "residual"])
def test_low_variance_samplers_keep_the_integer_part(name):
    rng = np.random.default_rng(12)
    n = 37
    for _ in range(200):
        counts = np.bincount(resampler(name)(WEIGHTS, n, rng), minlength=len(WEIGHTS))
        assert np.all(counts >= np.floor(n * WEIGHTS))
        if name == "systematic":
            assert np.all(counts <= np.ceil(n * WEIGHTS))


def by_definition(name: str, weights: np.ndarray, n: int, seed: int) -> np.ndarray:
    """The sorted samplers as written in Probabilistic Robotics: form the positions, locate each,
    with the uniforms the C++ sampler of that seed takes."""
    uniforms = rangelib.sampler_uniforms(seed, 0, n)
    cumulative = np.cumsum(weights)
    cumulative /= cumulative[-1]
    offsets = uniforms[0] if name == "systematic" else uniforms
    positions = (offsets + np.arange(n)) / n
    return np.minimum(np.searchsorted(cumulative, positions, side="right"), len(weights) - 1)


@pytest.mark.parametrize("name", ["systematic", "stratified"])
def test_sorted_samplers_pick_exactly_what_their_definition_picks(name):
    """The indices must be the definition's, ties on interval ends and empty intervals included."""
    rng = np.random.default_rng(13)
    for trial in range(600):
        weights = rng.random(int(rng.integers(1, 300))) ** rng.uniform(0.2, 8)
        weights[rng.random(len(weights)) < 0.3] = 0.0
        weights[0] += weights.sum() == 0
        if trial % 3 == 0:
            weights = np.round(weights * 8) / 8 + 1 / 8  # cumulative weights on multiples of 1 / 8
        n = int(rng.integers(1, 2000))
        seed = int(rng.integers(1 << 62))
        got = rangelib.draw(name, weights, n, seed=seed, stream=0)
        np.testing.assert_array_equal(got, by_definition(name, weights, n, seed))


def test_systematic_counts_on_interval_ends():
    """An interval ending on a systematic position as it rounds, or an ulp either side of one:
    where the O(N) closed form of the counts is off by one until corrected."""
    rng = np.random.default_rng(16)
    checked = 0
    for _ in range(3000):
        n, seed = int(rng.integers(1, 5000)), int(rng.integers(1 << 62))
        offset = rangelib.sampler_uniforms(seed, 0, 1)[0]
        end = (offset + int(rng.integers(0, n))) / n
        end = [end, np.nextafter(end, 0.0), np.nextafter(end, 2.0)][int(rng.integers(0, 3))]
        weights = np.array([end, 1.0 - end])
        if not 0.0 < end < 1.0 or np.cumsum(weights)[-1] != 1.0:
            continue  # the cumulative weights would not be `end` itself
        checked += 1
        counts = rangelib.draw_counts("systematic", weights, n, seed=seed, stream=0)
        np.testing.assert_array_equal(counts, np.bincount(by_definition("systematic", weights, n, seed), minlength=2))
    assert checked > 1000


def test_draws_are_keyed_by_seed_and_stream_and_do_not_depend_on_threads():
    weights = np.random.default_rng(17).random(3000)
    for name in RESAMPLERS:
        one = rangelib.draw(name, weights, 50_000, seed=5, stream=2, threads=1)
        np.testing.assert_array_equal(one, rangelib.draw(name, weights, 50_000, seed=5, stream=2, threads=2))
        assert not np.array_equal(one, rangelib.draw(name, weights, 50_000, seed=5, stream=3, threads=1))
        assert not np.array_equal(one, rangelib.draw(name, weights, 50_000, seed=6, stream=2, threads=1))


def test_bad_weights_are_refused():
    for weights in (np.zeros(4), np.array([0.5, -0.1]), np.array([np.nan, 1.0]), np.array([np.inf, 1.0]), np.zeros(0)):
        with pytest.raises(ValueError):
            rangelib.draw("systematic", weights, 10, seed=0, stream=0)


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_draw_counts_are_the_counts_of_the_same_draw(name):
    rng = np.random.default_rng(14)
    for _ in range(50):
        weights = rng.random(int(rng.integers(1, 500))) ** 3
        n, seed = int(rng.integers(1, 50000)), int(rng.integers(1 << 30))
        counts = draw_counts(name, weights, n, np.random.default_rng(seed))
        drawn = resampler(name)(weights, n, np.random.default_rng(seed))
        np.testing.assert_array_equal(counts, np.bincount(drawn, minlength=len(weights)))


def test_unnormalized_rounding_never_overflows():
    weights = np.full(1000, 1e-3) * (1 + 1e-12)  # sums slightly over 1
    for name in RESAMPLERS:
        assert resampler(name)(weights, 1000, np.random.default_rng(0)).max() < 1000


@pytest.mark.parametrize("name", sorted(RESAMPLERS))
def test_any_positive_scale_of_the_weights_draws_the_same(name):
    weights = np.random.default_rng(15).random(200)
    normalized = resampler(name)(weights / weights.sum(), 500, np.random.default_rng(3))
    for scale in (1e-300, 1.0 / weights.sum(), 7.0, 1e300):
        draw = resampler(name)(weights * scale, 500, np.random.default_rng(3))
        np.testing.assert_array_equal(draw, normalized)  # the same indices, not only valid ones
    counts = np.bincount(resampler(name)(weights * 1e6, 100_000, np.random.default_rng(4)), minlength=200)
    np.testing.assert_allclose(counts / 100_000, weights / weights.sum(), atol=0.003)


def test_resample_rule():
    assert should_resample(49.0, 100, 0.5)
    assert not should_resample(50.0, 100, 0.5)
    assert should_resample(99.9, 100, 1.0)
    assert not should_resample(0.5, 100, 0.0)


def test_unknown_resampler():
    with pytest.raises(LocalizerError, match="unknown resampler"):
        resampler("bogus")


@pytest.mark.parametrize("k", [2, 3, 10, 50, 400])
def test_kld_count_is_fox_2003s_bound(k):
    """k occupied bins -> n = (k - 1) / (2 eps) {1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) z}^3
    (Fox 2003, eq. 13: the Wilson-Hilferty form of the chi-square quantile chi2_{k-1, 1-delta})."""
    from scipy.stats import chi2, norm

    particles = np.column_stack([0.25 + 0.5 * np.arange(k), np.full(k, 0.25), np.full(k, 0.1)])  # one per x bin
    epsilon, z = 0.05, float(norm.ppf(0.99))
    a = 2.0 / (9.0 * (k - 1))
    wanted = int(np.ceil((k - 1) / (2 * epsilon) * (1 - a + np.sqrt(a) * z) ** 3))
    assert kld_count(particles, (0.5, 0.2), epsilon, z, 1, 10**9) == wanted
    # The approximation is within 1% of the chi-square quantile it stands for, from a few bins on.
    if k >= 10:
        assert wanted == pytest.approx(chi2.ppf(0.99, k - 1) / (2 * epsilon), rel=0.01)
    # Clipped to [low, high]; one bin asks for the fewest.
    assert kld_count(particles, (0.5, 0.2), epsilon, z, wanted + 5, 10**9) == wanted + 5
    assert kld_count(particles, (0.5, 0.2), epsilon, z, 1, wanted - 1) == wanted - 1
    assert kld_count(particles[:1].repeat(7, axis=0), (0.5, 0.2), epsilon, z, 123, 10**9) == 123


def test_kept_modes_never_take_more_than_their_share_of_the_particles():
    """Four clusters, the heaviest drawn alone: each light one is topped up to mode_particles, but
    never past particles_wanted / keep_modes (80 / 4 = 20 here), so the kept clusters together
    never take more than the configured count."""
    rng = np.random.default_rng(8)
    centres = np.repeat([0.0, 10.0, 20.0, 30.0], 50)
    particles = np.column_stack([centres + rng.normal(0, 0.05, 200), rng.normal(0, 0.05, 200), np.zeros(200)])
    # The light clusters are so light (1e-6 each, e^-14 of the heavy one: within the e^-100 floor)
    # that a systematic draw of 80 misses them all but with probability 80 * 3e-6.
    weights = np.r_[np.full(50, (1 - 3e-6) / 50), np.full(150, 1e-6 / 50)]
    core = rangelib.FilterCore(8)
    core.set_particles(particles)
    core.set_weights(weights)
    core.resample("systematic", 80, keep_modes=4, mode_particles=100, wanted=80, threads=1)
    cluster = np.round(core.particles[:, 0] / 10).astype(int)
    assert np.bincount(cluster, minlength=4).tolist() == [80, 20, 20, 20]
    # Each cluster keeps its weight, shared equally by its particles.
    np.testing.assert_allclose(np.bincount(cluster, weights=core.weights, minlength=4), [1 - 3e-6, 1e-6, 1e-6, 1e-6],
                               rtol=1e-9)
    for k in range(4):
        assert np.ptp(core.weights[cluster == k]) <= 1e-12 * core.weights[cluster == k].max()


@pytest.mark.parametrize("bad", [{"threshold": 1.5}, {"threshold": -0.1}, {"kld_epsilon": 0.0}, {"kld_z": -1.0},
                                 {"keep_modes": -1}, {"mode_particles": 0}, {"mode_log_floor": 0.0}])
def test_bad_resampling_parameters_are_refused(bad):
    from localizer.core.resampling import ResamplingParams

    with pytest.raises(LocalizerError, match=next(iter(bad))):
        ResamplingParams(**bad)
