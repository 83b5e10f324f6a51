"""The numpy reference caster against known answers and a brute-force oracle."""

import numpy as np
import pytest

import rangelib
from rangelib.reference import reference_ranges, to_grid_rays


def brute_force_ranges(grid: rangelib.OccupancyGrid, max_range: float, poses: np.ndarray) -> np.ndarray:
    """Intersect every ray with every occupied square (slab test), keep the nearest hit."""
    x, y, dx, dy = to_grid_rays(grid, poses)
    rows, cols = np.nonzero(grid.occupied)
    out = np.full(x.size, max_range / grid.resolution)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(x.size):
            enter, leave = np.zeros(rows.size) - np.inf, np.zeros(rows.size) + np.inf
            ok = np.ones(rows.size, bool)
            for p, d, lo in ((x[i], dx[i], cols), (y[i], dy[i], rows)):
                if d == 0:
                    ok &= (p >= lo) & (p <= lo + 1)
                else:
                    a, b = (lo - p) / d, (lo + 1 - p) / d
                    enter, leave = np.maximum(enter, np.minimum(a, b)), np.minimum(leave, np.maximum(a, b))
            ok &= (enter <= leave) & (leave >= 0)
            if ok.any():
                out[i] = min(out[i], max(0.0, enter[ok].min()))
    return out * grid.resolution


def test_known_answers_on_a_hand_made_grid():
    occ = np.zeros((5, 8), bool)
    occ[2, 6] = True  # the square [6, 7] x [2, 3]
    occ[0, 0] = True
    grid = rangelib.OccupancyGrid(occ, resolution=0.5)
    poses = np.array([
        [0.25, 1.25, 0.0],        # along row 2 towards cell (2, 6): hits x = 6 cells -> 2.75 m
        [3.25, 1.25, np.pi],      # from inside (2, 6)
        [0.25, 0.25, 0.3],        # inside (0, 0)
        [0.25, 1.25, np.pi / 2],  # up column 0 and out of the grid
        [-1.0, 1.25, 0.0],        # from outside the grid, enters and hits
        [3.75, 1.25, np.pi],      # backwards from behind cell (2, 6): x = 7 cells -> 0.25 m
    ])
    expected = np.array([3.0 - 0.25, 0.0, 0.0, 10.0, 3.0 + 1.0, 0.25])
    np.testing.assert_allclose(reference_ranges(grid, 10.0, poses), expected, atol=1e-12)


def test_origin_yaw_and_translation_are_honoured():
    occ = np.zeros((4, 4), bool)
    occ[0, 3] = True  # grid x in [3, 4] cells
    # Grid rotated by +90 degrees: its +x is the world +y. Lower-left corner at (1, 2).
    grid = rangelib.OccupancyGrid(occ, resolution=1.0, origin=(1.0, 2.0, np.pi / 2))
    # World point (0.5, 2.0) is grid (0.0, 0.5); world heading +y is grid heading 0.
    r = reference_ranges(grid, 10.0, np.array([[0.5, 2.0, np.pi / 2]]))
    np.testing.assert_allclose(r, [3.0], atol=1e-12)


def test_empty_and_full_grids():
    empty = rangelib.OccupancyGrid(np.zeros((3, 7), bool), 0.1)
    full = rangelib.OccupancyGrid(np.ones((3, 7), bool), 0.1)
    poses = np.array([[0.35, 0.15, 1.0], [5.0, 5.0, 0.0]])
    np.testing.assert_array_equal(reference_ranges(empty, 2.0, poses), [2.0, 2.0])
    np.testing.assert_allclose(reference_ranges(full, 2.0, poses[:1]), [0.0])


def test_non_finite_queries_give_nan():
    grid = rangelib.OccupancyGrid(np.eye(3, dtype=bool))
    r = reference_ranges(grid, 5.0, np.array([[np.nan, 1, 0], [1, np.inf, 0], [1, 1, np.nan], [0.5, 2.5, 0]]))
    assert np.isnan(r[:3]).all() and np.isfinite(r[3])


@pytest.mark.parametrize("seed", range(6))
def test_matches_brute_force_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 25, 2)
    occ = rng.random((h, w)) < rng.uniform(0.02, 0.4)
    grid = rangelib.OccupancyGrid(occ, resolution=rng.uniform(0.05, 2.0), origin=(*rng.normal(0, 3, 2), rng.uniform(-4, 4)))
    uv = np.c_[rng.uniform(-0.5 * w, 1.5 * w, 300), rng.uniform(-0.5 * h, 1.5 * h, 300)]
    poses = np.c_[grid.cell_to_world(uv), rng.uniform(-7, 7, 300)]
    max_range = rng.uniform(0.2, 2.0) * max(h, w) * grid.resolution
    np.testing.assert_allclose(
        reference_ranges(grid, max_range, poses), brute_force_ranges(grid, max_range, poses), rtol=0, atol=1e-9
    )
