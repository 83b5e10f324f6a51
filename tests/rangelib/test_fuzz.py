"""Fuzzing the ray casters' arguments with hypothesis: grids of any shape, resolution and origin
(extremes included), maximum ranges, poses and angles (NaN, inf, huge, on cell edges and
corners), every method through every call, out= and threads=. Whatever the input: a clear
ValueError at construction or defined ranges in [0, max_range], NaN exactly for non-finite
queries, one range per ray whatever the call, and the exact methods on the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import rangelib
from rangelib.reference import reference_ranges

FLOAT32_MAX = float(np.finfo(np.float32).max)
MAX_CELLS = 2.0**52

EXTREMES = [0.0, -0.0, 1e-300, -1e-300, 1e308, -1e308, 1.7e308, 1e15, -1e15, 0.5, 1.0, 2.0]
resolutions = st.one_of(st.sampled_from([1e-300, 1e-9, 0.05, 0.125, 1 / 3, 1.0, 1e9, 1e300, 5e-324]),
                        st.floats(1e-6, 1e6))
coordinates = st.one_of(st.floats(-1e6, 1e6), st.sampled_from(EXTREMES), st.floats(allow_nan=False, allow_infinity=False))
yaws = st.one_of(st.sampled_from([0.0, math.pi / 2, math.pi, 3.14, -math.pi / 4, 1e300]), st.floats(-10, 10))
max_ranges = st.one_of(st.floats(1e-3, 1e3), st.sampled_from([1e-300, 1e10, 3e38, 1e39, 1e300, math.inf, 0.0, -1.0]))
headings = st.one_of(st.sampled_from([0.0, math.pi / 4, math.pi / 2, -3 * math.pi / 4, math.atan(0.5), 1e300,
                                      math.nan, math.inf, -math.inf]),
                     st.floats(-10, 10), st.floats(allow_nan=True, allow_infinity=True))


@st.composite
def grids(draw) -> rangelib.OccupancyGrid:
    h, w = draw(st.integers(1, 10)), draw(st.integers(1, 10))
    occupied = draw(arrays(bool, (h, w)))
    return rangelib.OccupancyGrid(occupied, draw(resolutions), (draw(coordinates), draw(coordinates), draw(yaws)))


@st.composite
def poses_for(draw, grid: rangelib.OccupancyGrid) -> np.ndarray:
    """Poses on the grid's lattice (edges, corners, centres) and around it, or anywhere."""
    h, w = grid.shape
    n = draw(st.integers(1, 12))
    rows = []
    for _ in range(n):
        if draw(st.booleans()):
            uv = np.array([[draw(st.integers(-4, 2 * w + 4)) / 2, draw(st.integers(-4, 2 * h + 4)) / 2]])
            with np.errstate(all="ignore"):
                x, y = grid.cell_to_world(uv)[0]
        else:
            x, y = draw(coordinates), draw(coordinates)
        rows.append((x, y, draw(headings)))
    return np.array(rows, dtype=np.float64)


METHODS = {
    "Bresenham": lambda g, r, b: rangelib.Bresenham(g, r),
    "RayMarching": lambda g, r, b: rangelib.RayMarching(g, r),
    "CDDT": lambda g, r, b: rangelib.CDDT(g, r, theta_bins=b),
    "PCDDT": lambda g, r, b: rangelib.CDDT(g, r, theta_bins=b, prune=True),
    "GiantLUT": lambda g, r, b: rangelib.GiantLUT(g, r, theta_bins=b),
}
EXACT = {"Bresenham", "RayMarching"}


def invalid_queries(grid: rangelib.OccupancyGrid, poses: np.ndarray, angles: np.ndarray | None = None) -> np.ndarray:
    """Where a range must be NaN: a non-finite pose, or a heading not finite in the grid frame."""
    with np.errstate(all="ignore"):
        heading = poses[:, 2] - grid.origin[2]
        if angles is not None:
            heading = heading[:, None] + angles[None, :]
            return ~(np.isfinite(poses).all(axis=1)[:, None] & np.isfinite(heading))
        return ~(np.isfinite(poses).all(axis=1) & np.isfinite(heading))


def check_method(name: str, grid: rangelib.OccupancyGrid, max_range: float, bins: int, poses: np.ndarray,
                 angles: np.ndarray) -> None:
    refuse = not (0 < max_range <= FLOAT32_MAX) or not (max_range / grid.resolution <= MAX_CELLS)
    if refuse:
        with pytest.raises(ValueError, match="max_range"):
            METHODS[name](grid, max_range, bins)
        return
    caster = METHODS[name](grid, max_range, bins)
    n, k = len(poses), len(angles)
    many = caster.calc_range_many(poses, out=np.empty(n))
    nan = invalid_queries(grid, poses)
    np.testing.assert_array_equal(np.isnan(many), nan)
    assert np.all((many[~nan] >= 0) & (many[~nan] <= max_range))
    # One ray, one range: single calls, batches of one, threads, float32, a fan of one beam.
    np.testing.assert_array_equal([caster.calc_range(*p) for p in poses], many)
    np.testing.assert_array_equal(caster.calc_range_many(poses, out=np.empty(n), threads=2), many)
    np.testing.assert_array_equal(caster.calc_range_many(poses[::-1].copy(), out=np.empty(n))[::-1], many)
    np.testing.assert_array_equal(caster.calc_range_many(poses), many.astype(np.float32))
    np.testing.assert_array_equal(caster.calc_range_repeat_angles(poses, [0.0], out=np.empty((n, 1)))[:, 0], many)
    # Fans: threads do not matter; NaN exactly where the beam's heading is not finite.
    fan = caster.calc_range_repeat_angles(poses, angles, out=np.empty((n, k)))
    np.testing.assert_array_equal(caster.calc_range_repeat_angles(poses, angles, out=np.empty((n, k)), threads=3), fan)
    fan_nan = invalid_queries(grid, poses, angles)
    np.testing.assert_array_equal(np.isnan(fan), fan_nan)
    assert np.all((fan[~fan_nan] >= 0) & (fan[~fan_nan] <= max_range))
    table = np.full((8, 8), 0.5)
    weights = caster.eval_sensor_model(poses, angles, np.full(k, max_range / 2), table, log=True)
    np.testing.assert_array_equal(caster.eval_sensor_model(poses, angles, np.full(k, max_range / 2), table,
                                                           log=True, threads=2), weights)
    assert np.all(np.isnan(weights) | (weights <= 0))
    if name in EXACT:
        exact = reference_ranges(grid, max_range, poses)
        np.testing.assert_array_equal(np.isnan(exact), nan)
        err = np.abs(many - exact)[~nan] / grid.resolution
        assert np.all(err <= 1e-9 * np.maximum(1.0, exact[~nan] / grid.resolution)), (many, exact)


@st.composite
def cases(draw):
    grid = draw(grids())
    angles = np.array(draw(st.lists(headings, min_size=0, max_size=5)), dtype=np.float64)
    return grid, draw(max_ranges), draw(st.integers(1, 64)), draw(poses_for(grid)), angles


FAST = settings(max_examples=120, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
THOROUGH = settings(max_examples=600, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.parametrize("name", METHODS)
@FAST
@given(case=cases())
def test_any_arguments_give_defined_ranges(name, case):
    check_method(name, *case)


@pytest.mark.slow
@pytest.mark.parametrize("name", METHODS)
@THOROUGH
@given(case=cases())
def test_any_arguments_give_defined_ranges_thoroughly(name, case):
    check_method(name, *case)
