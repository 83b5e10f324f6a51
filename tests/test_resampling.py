"""Each resampler is unbiased; ESS and the resampling rule."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.resampling import RESAMPLERS, effective_sample_size, resampler, should_resample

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


def test_unnormalized_rounding_never_overflows():
    weights = np.full(1000, 1e-3) * (1 + 1e-12)  # sums slightly over 1
    for name in RESAMPLERS:
        assert resampler(name)(weights, 1000, np.random.default_rng(0)).max() < 1000


def test_effective_sample_size():
    assert effective_sample_size(np.full(50, 1 / 50)) == pytest.approx(50)
    assert effective_sample_size(np.eye(1, 50)[0]) == pytest.approx(1)
    assert effective_sample_size(np.r_[np.full(10, 0.1), np.zeros(40)]) == pytest.approx(10)


def test_resample_rule():
    assert should_resample(49.0, 100, 0.5)
    assert not should_resample(50.0, 100, 0.5)
    assert should_resample(99.9, 100, 1.0)
    assert not should_resample(0.5, 100, 0.0)


def test_unknown_resampler():
    with pytest.raises(LocalizerError, match="unknown resampler"):
        resampler("bogus")
