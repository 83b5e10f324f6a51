"""CDDT, pruned CDDT and GiantLUT against the exact caster on the shared maps.

These methods approximate on purpose: a query takes the nearest of ``theta_bins`` headings (and
CDDT the nearest half-cell lateral line, GLT the range from the cell's centre corrected by the
offset along the heading). The asserted levels are the measured ones: the smallest share over 4
seeds of 20,000 random rays each (500-cell range, poses uniform over the map grown by 10% each
side, uniform headings), minus one point (three standard errors of a share at n = 20,000).
Bresenham is the exact caster (checked against the numpy reference in test_equivalence.py).
"""

import numpy as np
import pytest

import rangelib

from shared_data import CDDT_MAPS, DATA, image_grid, random_poses

MARGIN = 0.01


def grids():
    basement = image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05)
    yield "basement_hallways_5cm", basement
    yield "synthetic", image_grid(CDDT_MAPS / "synthetic.map.png", 0.05)
    yield "mit_test_map_yaw", image_grid(DATA / "mit-stata" / "test_map.png", 0.0504, (1.75, 1.25, 3.14))
    yield "non_square_crop", rangelib.OccupancyGrid(basement.occupied[100:400, 50:1150], 0.05, (-3.0, 2.0, 0.7))


GRIDS = dict(grids())

# Measured minimum shares of rays within (0.5, 1, 2) cells of exact.
LEVELS = {
    ("CDDT", 108): {
        "basement_hallways_5cm": (0.724, 0.786, 0.848),
        "synthetic": (0.884, 0.909, 0.936),
        "mit_test_map_yaw": (0.941, 0.975, 0.986),
        "non_square_crop": (0.798, 0.849, 0.901),
    },
    ("CDDT", 1440): {  # the default
        "basement_hallways_5cm": (0.936, 0.967, 0.984),
        "synthetic": (0.974, 0.989, 0.996),
        "mit_test_map_yaw": (0.976, 0.989, 0.992),
        "non_square_crop": (0.959, 0.977, 0.989),
    },
    ("GiantLUT", 108): {
        "basement_hallways_5cm": (0.717, 0.781, 0.848),
        "synthetic": (0.883, 0.907, 0.935),
        "mit_test_map_yaw": (0.887, 0.949, 0.975),
        "non_square_crop": (0.784, 0.842, 0.899),
    },
}


def errors_in_cells(method, grid, max_range, seed, n=20000):
    poses = random_poses(grid, n, np.random.default_rng(seed))
    exact = rangelib.Bresenham(grid, max_range).calc_range_many(poses, out=np.empty(n))
    return np.abs(method.calc_range_many(poses, out=np.empty(n)) - exact) / grid.resolution


def build(kind, grid, max_range, bins):
    return rangelib.CDDT(grid, max_range, bins) if kind == "CDDT" else rangelib.GiantLUT(grid, max_range, bins)


@pytest.mark.parametrize("name", GRIDS)
@pytest.mark.parametrize("kind, bins", list(LEVELS), ids=lambda v: str(v))
def test_error_distribution_at_the_measured_level(kind, bins, name):
    grid = GRIDS[name]
    if kind == "GiantLUT" and name == "basement_hallways_5cm":
        pytest.skip("covered by the slow test below (a 300 MB table)")
    err = errors_in_cells(build(kind, grid, 500 * grid.resolution, bins), grid, 500 * grid.resolution, seed=11)
    for cells, level in zip((0.5, 1.0, 2.0), LEVELS[kind, bins][name]):
        assert np.mean(err <= cells) >= level - MARGIN, f"within {cells} cells: {np.mean(err <= cells):.4f}"


@pytest.mark.slow
def test_giant_lut_on_the_basement_map_at_the_measured_level():
    grid = GRIDS["basement_hallways_5cm"]
    lut = rangelib.GiantLUT(grid, 25.0, 108)
    assert lut.memory_bytes <= 297 * 2**20  # range_libc's table at these settings
    err = errors_in_cells(lut, grid, 25.0, seed=12)
    for cells, level in zip((0.5, 1.0, 2.0), LEVELS["GiantLUT", 108]["basement_hallways_5cm"]):
        assert np.mean(err <= cells) >= level - MARGIN


def test_default_cddt_meets_the_accuracy_target_on_the_basement_map():
    """Issue 3: the accurate default puts at least 95% of rays within one cell of exact."""
    grid = GRIDS["basement_hallways_5cm"]
    h, w = grid.shape
    rng = np.random.default_rng(5)  # queries inside the map only, as the benchmark's
    poses = np.c_[grid.cell_to_world(np.c_[rng.uniform(0, w, 20000), rng.uniform(0, h, 20000)]),
                  rng.uniform(-np.pi, np.pi, 20000)]
    cddt = rangelib.CDDT(grid, 25.0)
    exact = rangelib.Bresenham(grid, 25.0).calc_range_many(poses, out=np.empty(len(poses)))
    err = np.abs(cddt.calc_range_many(poses, out=np.empty(len(poses))) - exact) / grid.resolution
    assert np.mean(err <= 1.0) >= 0.95
    assert cddt.memory_bytes < 64 * 2**20


@pytest.mark.parametrize("name", GRIDS)
def test_pruned_cddt_answers_exactly_as_cddt(name):
    grid = GRIDS[name]
    rng = np.random.default_rng(3)
    cddt = rangelib.CDDT(grid, 500 * grid.resolution, 108)
    pcddt = rangelib.CDDT(grid, 500 * grid.resolution, 108, prune=True)
    assert pcddt.pruned and not cddt.pruned
    assert pcddt.intervals <= cddt.intervals
    poses = random_poses(grid, 20000, rng)
    np.testing.assert_array_equal(pcddt.calc_range_many(poses), cddt.calc_range_many(poses))
    angles = np.linspace(-np.pi, np.pi, 37)
    np.testing.assert_array_equal(pcddt.calc_range_repeat_angles(poses[:500], angles),
                                  cddt.calc_range_repeat_angles(poses[:500], angles))


def test_pruning_to_a_free_region_keeps_its_answers_and_drops_what_it_cannot_reach():
    grid = GRIDS["basement_hallways_5cm"]
    h, w = grid.shape
    free = np.zeros(grid.shape, bool)
    free[500:700, 500:700] = True  # queries only from this block
    free &= ~grid.occupied
    cddt = rangelib.CDDT(grid, 25.0, 108)
    pruned = rangelib.CDDT(grid, 25.0, 108).prune(free)
    assert pruned.intervals < 0.5 * cddt.intervals
    rng = np.random.default_rng(4)
    rows, cols = np.nonzero(free)
    pick = rng.integers(0, len(rows), 20000)
    uv = np.c_[cols[pick] + rng.uniform(0, 1, 20000), rows[pick] + rng.uniform(0, 1, 20000)]
    poses = np.c_[grid.cell_to_world(uv), rng.uniform(-np.pi, np.pi, 20000)]
    np.testing.assert_array_equal(pruned.calc_range_many(poses), cddt.calc_range_many(poses))
