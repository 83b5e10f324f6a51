"""The likelihood field written out for the tests: the distances its field holds (scipy's EDT),
and its kernel's quantization (each beam's log p is taken to the nearest of 65536 evenly spaced
levels between its value at max_dist and at 0)."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

LEVELS = 65536


def surface_distance(blocking: np.ndarray) -> np.ndarray:
    """Cells from each cell's centre to the surface of ``blocking`` (H, W): for a free cell to the
    nearest point of a blocking cell's square, for a blocking one to the nearest point of a free
    cell's square, the world outside the grid free; +inf in a free cell when nothing blocks.

    Those nearest points lie on the lattice of half cells, (2H + 1, 2W + 1) points: scipy's EDT
    there, to the points of the blocking squares and to those of the free squares.
    """
    if not blocking.any():
        return np.full(blocking.shape, np.inf)
    h, w = blocking.shape
    on_blocking, on_free = np.zeros((2 * h + 1, 2 * w + 1), bool), np.zeros((2 * h + 1, 2 * w + 1), bool)
    for dr in range(3):
        for dc in range(3):  # a cell's square: the 3 x 3 lattice points around its centre
            on_blocking[dr : dr + 2 * h : 2, dc : dc + 2 * w : 2] |= blocking
            on_free[dr : dr + 2 * h : 2, dc : dc + 2 * w : 2] |= ~blocking
    on_free[[0, -1], :] = on_free[:, [0, -1]] = True  # the grid's edge touches the world outside
    to_free = ndimage.distance_transform_edt(~on_free)[1::2, 1::2] / 2
    to_blocking = ndimage.distance_transform_edt(~on_blocking)[1::2, 1::2] / 2
    return np.where(blocking, to_free, to_blocking)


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
