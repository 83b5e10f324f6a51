"""Ray marching's batched calls march eight rays at once in vector lanes (with AVX2); a single
``calc_range`` takes the scalar steps. Both must give the same range to the bit, however the
lanes fill, empty and refill."""

import numpy as np
import pytest

import rangelib

from shared_data import CDDT_MAPS, image_grid, random_poses


def singles(method: rangelib.RayMarching, poses: np.ndarray) -> np.ndarray:
    return np.array([method.calc_range(*p) for p in poses])


def blobs_grid(seed: int, yaw: float = 0.0) -> rangelib.OccupancyGrid:
    """A 60 x 80 grid of random cells and a solid block, 0.1 m cells."""
    rng = np.random.default_rng(seed)
    occ = rng.random((60, 80)) < 0.02
    occ[20:30, 35:50] = True
    return rangelib.OccupancyGrid(occ, 0.1, origin=(-1.0, 0.5, yaw))


@pytest.mark.parametrize("n", [*range(1, 18), 63, 64, 65, 1000])
def test_batches_of_any_length_answer_as_single_calls(n):
    """Fewer rays than lanes leave lanes empty from the start; more refill them as rays end."""
    grid = blobs_grid(n, yaw=0.3)
    rm = rangelib.RayMarching(grid, 4.0)
    rng = np.random.default_rng(n)
    poses = random_poses(grid, n, rng, margin=0.5)
    poses[rng.random(n) < 0.1, rng.integers(0, 3)] = np.nan
    np.testing.assert_array_equal(rm.calc_range_many(poses, out=np.empty(n), threads=1), singles(rm, poses))


def test_rays_along_grid_lines_and_axes_answer_as_single_calls():
    """Starts on cell corners and edges, headings along the axes and diagonals (a direction
    component exactly zero, or one of -0.0), starts in occupied cells and on the grid's edges."""
    grid = blobs_grid(1)
    rm = rangelib.RayMarching(grid, 3.0)
    xs = -1.0 + 0.1 * np.array([0, 1, 17, 40, 79.5, 80])
    ys = 0.5 + 0.1 * np.array([0, 3, 25, 59, 60])
    headings = np.array([0.0, -0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi, -np.pi / 2, -np.pi / 4, 1e-300])
    x, y, a = np.meshgrid(xs, ys, headings, indexing="ij")
    poses = np.c_[x.ravel(), y.ravel(), a.ravel()]
    np.testing.assert_array_equal(rm.calc_range_many(poses, out=np.empty(len(poses))), singles(rm, poses))
    # A fan beam at angle 0 is the pose's own ray to the bit (other angles turn the direction by
    # a rotation, not a sine of the sum, so they may differ from a single call in the last bit).
    fans = rm.calc_range_repeat_angles(poses, np.array([0.0, -0.0]), out=np.empty((len(poses), 2)))
    np.testing.assert_array_equal(fans, np.c_[singles(rm, poses), singles(rm, poses)])


@pytest.mark.parametrize("max_range", [0.05, 0.35, 1e4])
def test_short_and_long_limits_answer_as_single_calls(max_range):
    """A limit within the first jump, a few cells, and far beyond the grid."""
    grid = blobs_grid(2)
    rm = rangelib.RayMarching(grid, max_range)
    poses = random_poses(grid, 3000, np.random.default_rng(3), margin=0.2)
    np.testing.assert_array_equal(rm.calc_range_many(poses, out=np.empty(len(poses))), singles(rm, poses))


def test_a_ray_answers_the_same_in_any_batch():
    """The basement's fans in one call, and pose by pose (each call starts with empty lanes and
    ends with lanes emptying): a lane's ray owes nothing to the rays before it in that lane."""
    grid = image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05)
    rm = rangelib.RayMarching(grid, 25.0)
    poses = random_poses(grid, 100, np.random.default_rng(4))
    angles = np.linspace(-np.pi / 2, np.pi / 2, 61)
    together = rm.calc_range_repeat_angles(poses, angles, out=np.empty((100, 61)), threads=1)
    alone = np.vstack([rm.calc_range_repeat_angles(p[None], angles, out=np.empty((1, 61))) for p in poses])
    np.testing.assert_array_equal(together, alone)
