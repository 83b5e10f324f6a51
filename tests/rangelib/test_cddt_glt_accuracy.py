"""CDDT, pruned CDDT and GiantLUT against the exact caster on the shared maps.

These methods approximate on purpose, and their construction says by how much: a query at
heading theta is answered along the nearest of ``theta_bins`` headings, at most ``pi /
theta_bins`` away; CDDT answers along the nearest of its lateral lines, half a cell apart, from
the query's projection on it (the start moved sideways by at most a quarter cell); GLT answers
from the centre of the query's cell, the range corrected by the centre's offset along the
heading (the start moved by at most half a cell diagonal, sqrt(2) / 2 cells, each way), and its
table holds the range along the lateral line nearest that centre (lines a cell apart: half a
cell more sideways). So every
answer is, within the one cell by which the tables quantize a range, the exact range of a ray of
the query's *family*: heading within ``pi / theta_bins``, start moved within those bounds, less
the move along the heading. The test casts the family exactly (Bresenham, itself checked
against the numpy reference in test_equivalence.py) on a 9 x 11 (x 5 along, GLT) grid of
headings and moves, and for the few rays whose answer falls outside that sample's hull (a corner
between two samples) on a 61 x 31 (x 21) grid; no ray may fall outside. The bound is the
method's, not a snapshot of its last run: a wrong bin, a lost line offset or a range off by
cells fails it.
"""

import numpy as np
import pytest

import rangelib

from shared_data import CDDT_MAPS, DATA, image_grid, random_poses


def grids():
    basement = image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05)
    yield "basement_hallways_5cm", basement
    yield "synthetic", image_grid(CDDT_MAPS / "synthetic.map.png", 0.05)
    yield "mit_test_map_yaw", image_grid(DATA / "mit-stata" / "test_map.png", 0.0504, (1.75, 1.25, 3.14))
    yield "non_square_crop", rangelib.OccupancyGrid(basement.occupied[100:400, 50:1150], 0.05, (-3.0, 2.0, 0.7))


GRIDS = dict(grids())
#: Largest (sideways, along the heading) move of a query's start, cells: CDDT's nearest half-cell
#: line (its range is measured from the query's own projection on it), GLT's cell centre and
#: then the one-cell-spaced line nearest that centre.
MOVES = {"CDDT": (0.25, 0.0), "GiantLUT": (np.sqrt(0.5) + 0.5, np.sqrt(0.5))}
CASES = [("CDDT", 108), ("CDDT", 1440), ("GiantLUT", 108)]  # the paper's setting, the default, GLT


def family_hull(grid, max_range, poses, theta_bins, lateral, along, samples):
    """Smallest and largest exact range (N,) over each pose's family: headings within
    pi / theta_bins, starts moved sideways within ``lateral`` cells and along the heading within
    ``along`` cells (that move taken off the range), ``samples`` = (headings, sideways, along) points."""
    exact = rangelib.Bresenham(grid, max_range)
    lo, hi = np.full(len(poses), np.inf), np.full(len(poses), -np.inf)
    headings, sideways, forward = samples
    for turn in np.linspace(-np.pi / theta_bins, np.pi / theta_bins, headings):
        theta = poses[:, 2] + turn
        c, s = np.cos(theta), np.sin(theta)
        for side in np.linspace(-lateral, lateral, sideways) * grid.resolution:
            for ahead in np.linspace(-along, along, forward if along else 1) * grid.resolution:
                moved = np.column_stack([poses[:, 0] + c * ahead - s * side, poses[:, 1] + s * ahead + c * side, theta])
                r = exact.calc_range_many(moved, out=np.empty(len(poses))) + ahead
                lo, hi = np.minimum(lo, r), np.maximum(hi, r)
    return lo, hi


def outside_family(kind, bins, grid, max_range, poses):
    """Indices of the poses whose answer is not within a cell of their family's exact ranges."""
    method = rangelib.CDDT(grid, max_range, bins) if kind == "CDDT" else rangelib.GiantLUT(grid, max_range, bins)
    answer = method.calc_range_many(poses, out=np.empty(len(poses)))
    cell = grid.resolution  # the tables' range quantization

    def outside(index, samples):
        lo, hi = family_hull(grid, max_range, poses[index], bins, *MOVES[kind], samples)
        return index[(answer[index] < lo - cell) | (answer[index] > hi + cell)]

    coarse = outside(np.arange(len(poses)), (9, 11, 5))
    return outside(coarse, (61, 31, 21)), coarse


@pytest.mark.parametrize("name", GRIDS)
@pytest.mark.parametrize("kind, bins", CASES, ids=lambda v: str(v))
def test_every_answer_is_the_exact_range_of_a_ray_of_its_family(kind, bins, name):
    grid = GRIDS[name]
    if kind == "GiantLUT" and name == "basement_hallways_5cm":
        pytest.skip("covered by the slow test below (a 300 MB table)")
    # 10,000 random rays (500-cell range, poses uniform over the map grown by 10% each side, some outside).
    poses = random_poses(grid, 10000, np.random.default_rng(11))
    outside, coarse = outside_family(kind, bins, grid, 500 * grid.resolution, poses)
    assert outside.size == 0, f"{outside.size} rays outside their family (of {coarse.size} outside its coarse sample)"


@pytest.mark.slow
def test_giant_lut_on_the_basement_map_answers_within_its_family():
    grid = GRIDS["basement_hallways_5cm"]
    poses = random_poses(grid, 20000, np.random.default_rng(12))
    assert rangelib.GiantLUT(grid, 25.0, 108).memory_bytes <= 297 * 2**20  # range_libc's table at these settings
    outside, _ = outside_family("GiantLUT", 108, grid, 25.0, poses)
    assert outside.size == 0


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
