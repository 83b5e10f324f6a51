"""Properties of exact ray casting on random small grids (hypothesis)."""

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

import rangelib

from shared_data import EXACT_METHODS
from rangelib.reference import reference_ranges


# Grids of 1 to 20 cells a side, a quarter of the cells occupied on average.
grids = st.tuples(st.integers(1, 20), st.integers(1, 20)).flatmap(
    lambda hw: arrays(bool, hw, elements=st.sampled_from([False, False, False, True]))
)
resolutions = st.floats(0.01, 3.0)
fractions = st.floats(0.0, 1.0)


def point_in(grid: rangelib.OccupancyGrid, fu: float, fv: float) -> np.ndarray:
    """World point at fractions (fu, fv) of the grid, nudged off cell boundaries and corners.

    On a boundary the exact answer flips with the last bit of rounding (the point is in the
    closed occupied square or just outside it), so hypothesis's favourite values 0, 0.5 and 1
    would test rounding, not ray casting. Offsets by different irrationals also keep a segment
    between two such points from passing exactly through a cell corner.
    """
    h, w = grid.shape
    return grid.cell_to_world(np.array([fu * w + np.sqrt(2) * 1e-7, fv * h + np.sqrt(3) * 1e-7]))


@settings(max_examples=60, deadline=None)
@given(grids, resolutions, st.floats(-4, 4), fractions, fractions, fractions, fractions)
def test_exact_answers_are_symmetric(occ, res, yaw, fu, fv, gu, gv):
    """Between two free points with a clear line, each sees the other no nearer than their distance;
    and a ray from a to b stops at the same wall as one from b to a, mirrored."""
    grid = rangelib.OccupancyGrid(occ, res, (0.3, -0.2, yaw))
    a, b = point_in(grid, fu, fv), point_in(grid, gu, gv)
    dist = np.linalg.norm(b - a)
    if dist < 1e-6:
        return
    heading = np.arctan2(*(b - a)[::-1])
    big = 100 * res * max(occ.shape)
    fwd = reference_ranges(grid, big, np.array([[*a, heading]]))[0]
    back = reference_ranges(grid, big, np.array([[*b, heading + np.pi]]))[0]
    # The segment ab is clear iff both rays reach past it; else both stop on it.
    assert (fwd >= dist - 1e-9) == (back >= dist - 1e-9)
    for cls in EXACT_METHODS:
        m = cls(grid, big)
        np.testing.assert_allclose(m.calc_range(*a, heading), fwd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(m.calc_range(*b, heading + np.pi), back, rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(grids, resolutions, st.floats(-4, 4), st.floats(-7, 7))
def test_zero_inside_obstacles_and_max_range_in_empty_grids(occ, res, yaw, theta):
    grid = rangelib.OccupancyGrid(occ, res, (0.0, 0.0, yaw))
    empty = rangelib.OccupancyGrid(np.zeros_like(occ), res, (0.0, 0.0, yaw))
    rows, cols = np.nonzero(occ)
    centres = grid.cell_to_world(np.c_[cols + 0.5, rows + 0.5]) if rows.size else np.empty((0, 2))
    for cls in EXACT_METHODS:
        if rows.size:
            r = cls(grid, 5.0).calc_range_many(np.c_[centres, np.full(rows.size, theta)])
            assert np.all(r == 0)
        e = cls(empty, 5.0).calc_range_many(np.c_[centres + 0.01, np.full(len(centres), theta)])
        assert np.all(e == np.float32(5.0))


@settings(max_examples=40, deadline=None)
@given(grids, st.integers(1, 5), st.lists(st.sampled_from([np.nan, np.inf, -np.inf, 0.5]), min_size=3, max_size=3))
def test_nan_in_nan_out_and_thread_invariance(occ, threads, pose):
    grid = rangelib.OccupancyGrid(occ, 0.1)
    poses = np.array([pose, [0.05, 0.05, 0.3]] * 50)
    for cls in EXACT_METHODS:
        m = cls(grid, 2.0)
        r = m.calc_range_many(poses, threads=threads)
        assert np.isnan(r[0]) == (not np.all(np.isfinite(pose)))
        assert np.isfinite(r[1])
        np.testing.assert_array_equal(r, m.calc_range_many(poses, threads=1))
