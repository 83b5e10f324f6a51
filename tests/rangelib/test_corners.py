"""Rays through cell corners: every exact method, the numpy reference and an exact rational walk
agree on the lattice families where they used to differ (45-degree rays from cell centres and
from corners, atan(1/2) rays from corners). Cells are closed squares, so a ray through a corner
touches all four cells there and stops at the first occupied one (docs/RAY_CASTING.md).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

import rangelib
from rangelib.reference import reference_ranges

from shared_data import EXACT_METHODS


def exact_walk(occupied: np.ndarray, x: Fraction, y: Fraction, ax: int, ay: int) -> float | None:
    """Range in cells of the ray (x, y) + s (ax, ay) in exact arithmetic, None if it leaves the
    grid: the start cell is (floor(y), floor(x)) clamped to the grid; through a corner an
    occupied side cell is a hit at the corner, else the walk goes on diagonally."""
    h, w = occupied.shape

    def blocked(r: int, c: int) -> bool:
        return 0 <= r < h and 0 <= c < w and bool(occupied[r, c])

    r, c = min(max(math.floor(y), 0), h - 1), min(max(math.floor(x), 0), w - 1)
    sc, sr = (1 if ax > 0 else -1), (1 if ay > 0 else -1)
    s = Fraction(0)
    while True:
        if blocked(r, c):
            return float(s) * math.hypot(ax, ay)
        tc = (c + (ax > 0) - x) / ax if ax else None
        tr = (r + (ay > 0) - y) / ay if ay else None
        if tc is not None and tr is not None and tc == tr:
            s = max(s, tc)
            if blocked(r, c + sc):
                c += sc
            elif blocked(r + sr, c):
                r += sr
            else:
                r, c = r + sr, c + sc
        elif tr is None or (tc is not None and tc < tr):
            s, c = max(s, tc), c + sc
        else:
            s, r = max(s, tr), r + sr
        if not (0 <= r < h and 0 <= c < w):
            return None


def lattice_rays(grid_shape, starts: str, directions) -> list[tuple[Fraction, Fraction, int, int]]:
    h, w = grid_shape
    if starts == "centres":
        points = [(Fraction(2 * c + 1, 2), Fraction(2 * r + 1, 2)) for r in range(h) for c in range(w)]
    else:
        points = [(Fraction(c), Fraction(r)) for r in range(h + 1) for c in range(w + 1)]
    return [(x, y, ax, ay) for x, y in points for ax, ay in directions]


DIAGONALS = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
KNIGHT = [(2, 1), (1, 2), (-1, 2), (-2, 1), (-2, -1), (-1, -2), (1, -2), (2, -1)]
FAMILIES = {
    "45deg_from_centres": ("centres", DIAGONALS),
    "45deg_from_corners": ("corners", DIAGONALS),
    "atan_half_from_corners": ("corners", KNIGHT),
}
RESOLUTION, ORIGIN = 0.25, (-2.0, 3.0, 0.0)  # exact in binary: the lattice stays exact in metres


@pytest.fixture(scope="module")
def lattice_grid() -> rangelib.OccupancyGrid:
    occupied = np.random.default_rng(7).random((24, 30)) < 0.25
    return rangelib.OccupancyGrid(occupied, RESOLUTION, ORIGIN)


@pytest.fixture(scope="module", params=list(FAMILIES))
def family(request: pytest.FixtureRequest, lattice_grid: rangelib.OccupancyGrid):
    """(poses, exact ranges in metres, max_range) of one lattice family."""
    starts, directions = FAMILIES[request.param]
    occupied = lattice_grid.occupied
    rays = lattice_rays(occupied.shape, starts, directions)
    max_range = 100.0 * RESOLUTION  # beyond the diagonal: only the grid's edge ends a ray
    exact = []
    for x, y, ax, ay in rays:
        cells = exact_walk(occupied, x, y, ax, ay)
        exact.append(max_range if cells is None else cells * RESOLUTION)
    poses = np.array([[ORIGIN[0] + float(x) * RESOLUTION, ORIGIN[1] + float(y) * RESOLUTION,
                       math.atan2(ay, ax)] for x, y, ax, ay in rays])
    return poses, np.array(exact), max_range


def mismatches(got: np.ndarray, exact: np.ndarray) -> int:
    return int(np.sum(~(np.abs(got - exact) <= 1e-9 * RESOLUTION)))


def test_the_reference_takes_the_corner_rule(lattice_grid, family):
    poses, exact, max_range = family
    assert mismatches(reference_ranges(lattice_grid, max_range, poses), exact) == 0
    assert 0.2 < np.mean(exact < max_range) < 0.95 and np.mean(exact == 0) < 0.5


@pytest.mark.parametrize("method", EXACT_METHODS, ids=lambda m: m.__name__)
def test_exact_methods_take_the_corner_rule_in_every_call(method, lattice_grid, family):
    poses, exact, max_range = family
    caster = method(lattice_grid, max_range)
    many = caster.calc_range_many(poses, out=np.empty(len(poses)))
    fan = caster.calc_range_repeat_angles(poses, [0.0], out=np.empty((len(poses), 1)))[:, 0]
    single = np.array([caster.calc_range(*p) for p in poses[:500]])
    assert mismatches(many, exact) == 0
    assert mismatches(fan, exact) == 0
    assert mismatches(single, exact[:500]) == 0


def test_the_issue_grid_a_ray_through_a_corner_of_an_occupied_cell():
    occupied = np.zeros((3, 3), bool)
    occupied[0, 1] = True
    grid = rangelib.OccupancyGrid(occupied, 1.0)
    pose = np.array([[0.5, 0.5, math.pi / 4]])
    expected = math.sqrt(0.5)
    assert reference_ranges(grid, 10.0, pose)[0] == pytest.approx(expected, abs=1e-12)
    for method in EXACT_METHODS:
        assert method(grid, 10.0).calc_range(0.5, 0.5, math.pi / 4) == pytest.approx(expected, abs=1e-12)
