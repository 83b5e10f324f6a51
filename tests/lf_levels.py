"""The likelihood field kernel's quantization, written out for the tests: each beam's log p is
taken to the nearest of 65536 evenly spaced levels between its value at max_dist and at 0."""

from __future__ import annotations

import numpy as np

LEVELS = 65536


def log_p(d, *, sigma_hit: float, z_hit: float, z_rand: float, range_max: float):
    """log(z_hit N(d; 0, sigma_hit) + z_rand / range_max), p floored at the smallest normal double."""
    p = z_hit * np.exp(-(np.asarray(d, float) ** 2) / (2 * sigma_hit**2)) / (np.sqrt(2 * np.pi) * sigma_hit)
    return np.log(np.maximum(p + z_rand / range_max, np.finfo(float).tiny))


def half_level(max_dist: float, *, sigma_hit: float, z_hit: float, z_rand: float, range_max: float, **_) -> float:
    """Half the distance between two levels: the most a beam's log p may be off."""
    model = dict(sigma_hit=sigma_hit, z_hit=z_hit, z_rand=z_rand, range_max=range_max)
    return float(log_p(0.0, **model) - log_p(max_dist, **model)) / (2 * (LEVELS - 1))


def used_beams(ranges, range_max: float) -> int:
    with np.errstate(invalid="ignore"):
        return int(((np.asarray(ranges) >= 0) & (np.asarray(ranges) < range_max)).sum())


def assert_within_levels(got, expected, ranges, max_dist: float, *, squash: float = 1.0, log: bool = True, **model):
    """got (N,) equals expected up to the quantization bound of the used beams (NaN where expected is)."""
    got, expected = np.asarray(got, float), np.asarray(expected, float)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    bound = squash * used_beams(ranges, model["range_max"]) * half_level(max_dist, **model)
    ok = ~np.isnan(expected)
    if log:
        # The fp slack covers the sum of K doubles; the bound itself is the documented model's.
        np.testing.assert_array_less(np.abs(got[ok] - expected[ok]), bound + 1e-12 * (1 + np.abs(expected[ok])))
    else:
        np.testing.assert_array_less(np.abs(got[ok] - expected[ok]), np.expm1(bound + 1e-12) * expected[ok] + 1e-300)
