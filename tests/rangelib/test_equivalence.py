"""Each compiled ray caster against the exact numpy reference, on the shared maps.

Bresenham and RayMarching are exact (the walk visits every crossed cell; marching only jumps by
distances that cannot pass an obstacle and walks cells near one), so they must agree with the
reference to rounding on every ray (measured: at most 3e-11 cells on 20,000 rays per map and
range), far inside the issue's "within one cell on 99.5% of rays". A ray that grazes a cell
corner within rounding could flip; random queries have not met one.
"""

import numpy as np
import pytest

import rangelib
from rangelib.reference import reference_ranges

from shared_data import CDDT_MAPS, DATA, EXACT_METHODS, image_grid, random_poses



def wean_grid() -> rangelib.OccupancyGrid:
    """The Wean Hall map, occupancy 1 - P(free) > 0.65 or unknown, as the localizer sees it."""
    import gzip

    with gzip.open(DATA / "cmu-wean" / "wean.dat.gz", "rt") as f:
        lines = f.read().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("global_map[0]")) + 1
    values = np.array([line.split() for line in lines[start:start + 800]], float)  # [x, y]
    occupied = (values < 0) | (1 - values > 0.65)
    return rangelib.OccupancyGrid(occupied.T, 0.1)


def grids():
    yield "basement_hallways_5cm", image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05)
    yield "synthetic", image_grid(CDDT_MAPS / "synthetic.map.png", 0.05)
    yield "mit_test_map_yaw", image_grid(DATA / "mit-stata" / "test_map.png", 0.0504, (1.75, 1.25, 3.14))
    yield "wean", wean_grid()
    basement = image_grid(CDDT_MAPS / "basement_hallways_5cm.png", 0.05).occupied
    yield "non_square_crop", rangelib.OccupancyGrid(basement[100:400, 50:1150], 0.05, (-3.0, 2.0, 0.7))


GRIDS = dict(grids())


def error_in_cells(method, grid, max_range, n, seed):
    poses = random_poses(grid, n, np.random.default_rng(seed))
    exact = reference_ranges(grid, max_range, poses)
    got = method(grid, max_range).calc_range_many(poses, out=np.empty(n))
    return np.abs(got - exact) / grid.resolution, exact


@pytest.mark.parametrize("method", EXACT_METHODS, ids=lambda m: m.__name__)
@pytest.mark.parametrize("name", GRIDS)
@pytest.mark.parametrize("max_range_cells", [20, 500, 5000])
def test_exact_methods_match_the_reference(method, name, max_range_cells):
    grid = GRIDS[name]
    max_range = max_range_cells * grid.resolution
    err, exact = error_in_cells(method, grid, max_range, 4000, seed=max_range_cells)
    assert err.max() < 1e-8, f"{np.mean(err > 1e-8):.3%} of rays off by more than 1e-8 cells, worst {err.max()}"
    assert 0.0 < np.mean(exact < max_range) and np.mean(exact == 0) < 1.0, "the queries must hit walls and miss them"


@pytest.mark.parametrize("method", EXACT_METHODS, ids=lambda m: m.__name__)
@pytest.mark.parametrize("seed", [0, 1])
def test_axis_rays_from_cell_edges_and_corners_match_the_reference(method, seed):
    """Rays along the axes from every cell corner, edge midpoint and centre, the grid's own edges
    included, on a grid whose lattice is exact in floating point (1/8 m cells): headings 0 and
    -0.0 run exactly along a row edge (dy == 0), the others leave an edge at a slant of ~1e-16.
    These are well conditioned (the ray's cells are those of floor(x), floor(y) for t > 0), and
    each method must give the reference's range to rounding. Bresenham took dy == 0 on a row
    edge as a distance of 0 * inf to the next row and walked off across rows (ranges 10x off, or
    -inf); ray marching cut rays along the grid's top edge off at their first jump."""
    rng = np.random.default_rng(seed)
    occupied = rng.random((60, 80)) < 0.05
    occupied[20:30, 35:50] = True
    grid = rangelib.OccupancyGrid(occupied, 0.125)
    xs = np.r_[np.arange(81), np.arange(80) + 0.5] * 0.125
    ys = np.r_[np.arange(61), np.arange(60) + 0.5] * 0.125
    headings = np.array([0.0, -0.0, np.pi / 2, np.pi, -np.pi / 2, 3 * np.pi / 2, -np.pi])
    x, y, a = np.meshgrid(xs, ys, headings, indexing="ij")
    poses = np.c_[x.ravel(), y.ravel(), a.ravel()]
    max_range = 100 * 0.125
    exact = reference_ranges(grid, max_range, poses)
    got = method(grid, max_range).calc_range_many(poses, out=np.empty(len(poses)))
    err = np.abs(got - exact) / 0.125
    assert err.max() < 1e-9, f"{np.mean(err > 1e-9):.3%} of rays off, worst {err.max()} cells"
    assert 0.1 < np.mean(exact < max_range) < 0.99
