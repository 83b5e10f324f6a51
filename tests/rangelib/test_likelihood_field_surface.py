"""The likelihood field measures to the obstacles' surface: its distances against a brute-force
search over cell squares, and the pose that best explains noiseless scans is the true one."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import rangelib


def brute_force_surface(occ: np.ndarray) -> np.ndarray:
    """Cells from each cell centre to the nearest point of a cell of the other kind (a free cell
    for an occupied one, the world outside the grid included), by trying every cell."""
    h, w = occ.shape
    rows, cols = np.mgrid[0:h, 0:w]
    out = np.full(occ.shape, np.inf)
    for r in range(h):
        for c in range(w):
            other = ~occ if occ[r, c] else occ
            gap = np.hypot(np.maximum(np.abs(cols - c) - 0.5, 0), np.maximum(np.abs(rows - r) - 0.5, 0))[other]
            out[r, c] = gap.min() if gap.size else np.inf
            if occ[r, c]:  # the grid's edge, past which the world is free
                out[r, c] = min(out[r, c], r + 0.5, h - r - 0.5, c + 0.5, w - c - 0.5)
    return out


@settings(max_examples=60, deadline=None)
@given(occ=hnp.arrays(bool, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=14)),
       res=st.sampled_from([0.05, 0.1, 1.0]))
def test_distance_at_each_cell_centre_is_to_the_nearest_square_of_the_other_kind(occ, res):
    max_dist = 20 * res
    lf = rangelib.LikelihoodField(rangelib.OccupancyGrid(occ, res), max_dist)
    h, w = occ.shape
    rows, cols = np.mgrid[0:h, 0:w]
    centres = np.c_[(cols.ravel() + 0.5) * res, (rows.ravel() + 0.5) * res]
    expected = np.minimum(brute_force_surface(occ) * res, max_dist).ravel()
    np.testing.assert_allclose(lf.distance(centres), expected, rtol=1e-12, atol=0)


def test_a_face_is_half_a_cell_away_on_both_sides_and_depth_counts():
    """Across a 5-cell wall: free cells k cells before a face are k - 1/2 from it, the wall's cells
    as deep as they lie (a field to cell centres: k before, 0 inside)."""
    occ = np.zeros((3, 21), bool)
    occ[:, 8:13] = True  # columns 8-12
    lf = rangelib.LikelihoodField(rangelib.OccupancyGrid(occ, 1.0), 10.0)
    d = lf.distance(np.c_[np.arange(21) + 0.5, np.full(21, 1.5)])
    expected = [7.5, 6.5, 5.5, 4.5, 3.5, 2.5, 1.5, 0.5, 0.5, 1.5, 1.5, 1.5, 0.5, 0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5]
    np.testing.assert_array_equal(d, expected)  # the middle row of a 3-row grid: 1.5 to its edge


def lopsided_room(res: float) -> np.ndarray:
    """A 6 x 4 m room (walls 0.2 m), pillars on the right and a shelf along the top: the robot's
    forward laser sees faces toward -x and -y far more than toward +x and +y."""
    occ = np.zeros((round(4.0 / res), round(6.0 / res)), bool)

    def block(x0: float, x1: float, y0: float, y1: float) -> None:
        occ[round(y0 / res) : round(y1 / res), round(x0 / res) : round(x1 / res)] = True

    block(0.0, 6.0, 0.0, 0.2), block(0.0, 6.0, 3.8, 4.0), block(0.0, 0.2, 0.0, 4.0), block(5.8, 6.0, 0.0, 4.0)
    block(3.0, 3.4, 0.6, 1.0), block(4.2, 4.5, 1.6, 2.2), block(3.6, 3.9, 2.6, 3.0), block(2.0, 5.0, 3.4, 3.8)
    return occ


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_noiseless_scans_put_the_estimate_at_the_truth(res):
    """Scans cast exactly from known poses, the likelihood (squash 1/2.2) over a grid of shifts of
    1/20 cell out to 1.5 cells: its mean shift, the estimate of a cloud spread evenly over them, is
    within 0.15 cell of the truth on both axes. (The likelihood is flat across a cell, so it has no
    single best shift.) Scored to cell centres, as AMCL does, the mean lies 0.6-0.8 cell toward the
    faces the laser sees most: there the best scores put the endpoints inside the walls."""
    occ = lopsided_room(res)
    grid = rangelib.OccupancyGrid(occ, res)
    lf = rangelib.LikelihoodField(grid, 1.0)
    caster = rangelib.Bresenham(grid, 10.0)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 181)  # the CMU laser's half circle, 1 degree apart
    steps = np.arange(-30, 31) / 20 * res
    dx, dy = (a.ravel() for a in np.meshgrid(steps, steps))
    model = dict(sigma_hit=res, z_hit=0.95, z_rand=0.05, range_max=10.0, squash=1 / 2.2)
    rng = np.random.default_rng(0)
    for truth in np.c_[rng.uniform(0.8, 2.5, 6), rng.uniform(0.8, 3.0, 6), rng.uniform(-0.6, 0.6, 6)]:
        ranges = caster.calc_range_repeat_angles(truth[None], angles)[0].astype(float)
        shifted = np.c_[truth[0] + dx, truth[1] + dy, np.full(dx.size, truth[2])]
        log_w = lf.eval_sensor_model(shifted, angles, ranges, **model)
        w = np.exp(log_w - log_w.max())
        offset = np.array([dx @ w, dy @ w]) / w.sum() / res
        assert np.abs(offset).max() < 0.15, (truth, offset)


def test_at_the_longest_max_dist_every_distance_keeps_its_own_value():
    """255 cells around one occupied cell: over 10,000 distinct distances, each exact in 2 bytes."""
    occ = np.zeros((521, 521), bool)
    occ[260, 260] = True
    res = 0.0625  # a power of 2: 255 * res / res is 255 exactly
    lf = rangelib.LikelihoodField(rangelib.OccupancyGrid(occ, res), 255 * res)
    rows, cols = np.mgrid[0:521, 0:521]
    gap = np.hypot(np.maximum(np.abs(cols - 260) - 0.5, 0), np.maximum(np.abs(rows - 260) - 0.5, 0))
    gap[260, 260] = 0.5  # the cell itself: half a cell from the free cells around it
    expected = np.minimum(gap * res, 255 * res).ravel()
    got = lf.distance(np.c_[(cols.ravel() + 0.5) * res, (rows.ravel() + 0.5) * res])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)
    assert len(np.unique(got)) > 10_000
