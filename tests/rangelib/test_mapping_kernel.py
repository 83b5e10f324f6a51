"""Occupancy-grid mapping: the numpy reference against the 1D homework, the C++ kernel against the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rangelib
from rangelib import reference_mapping as ref

# The homework's lane: 10 cm cells over 2 m, a sensor at 0, ten readings (metres).
READINGS_CM = [101, 82, 91, 112, 99, 151, 96, 85, 99, 105]
HOMEWORK = ref.Model(l_occ=math.log(0.6 / 0.4), l_free=math.log(0.3 / 0.7), l_0=0.0, l_min=-100.0, l_max=100.0,
                     alpha=0.2)


def homework_expected() -> np.ndarray:
    """The lane's log-odds after the ten readings, from the rule itself in whole centimetres.

    Cell k is [10 k, 10 k + 10) cm. A reading z frees the cells wholly before it (10 k + 10 <= z)
    and occupies the cell holding it and the cells that start before z + 20 cm; log-odds add up.
    """
    l_occ, l_free = math.log(0.6 / 0.4), math.log(0.3 / 0.7)
    expected = np.zeros(20)
    for z in READINGS_CM:
        for k in range(20):
            if 10 * k + 10 <= z:
                expected[k] += l_free
            elif 10 * k < z + 20:
                expected[k] += l_occ
    return expected


def test_the_reference_reproduces_the_1d_homework():
    lane = np.zeros(20, dtype=np.float32)
    for z in READINGS_CM:
        lane = ref.lane_update(lane, z / 100.0, 0.1, HOMEWORK)
    expected = homework_expected()
    np.testing.assert_allclose(lane, expected, rtol=0, atol=1e-5)
    probability = 1 - 1 / (1 + np.exp(lane.astype(float)))
    binary = probability > 0.5
    # Cells up to 80 cm are before every reading (free ten times); 2 m and past 1.7 m are never seen.
    np.testing.assert_allclose(lane[:8], 10 * math.log(0.3 / 0.7), atol=1e-5)
    assert np.all(lane[18:] == 0) and np.all(probability[18:] == 0.5)
    assert list(np.flatnonzero(binary)) == [k for k in range(20) if expected[k] > 0]
    assert binary[10] and binary[11] and not binary[7]


def test_the_kernel_walks_the_lane_as_the_reference():
    grid = rangelib.LogOddsGrid((1, 20), 0.1, (0.0, -0.05, 0.0), l_occ=HOMEWORK.l_occ, l_free=HOMEWORK.l_free,
                                l_min=-100.0, l_max=100.0, alpha=0.2)
    for z in READINGS_CM:
        grid.integrate(np.zeros((1, 3)), np.zeros(1), np.array([[z / 100.0]]), math.inf)
    np.testing.assert_allclose(grid.logodds[0], homework_expected(), atol=1e-5)


def random_scans(rng: np.random.Generator, n: int, k: int, shape: tuple[int, int], resolution: float,
                 origin: tuple[float, float, float], max_range: float) -> tuple[np.ndarray, ...]:
    """Poses over the grid and a margin around it, beam angles, readings with no-readings and max-range ones."""
    h, w = shape
    yaw = origin[2]
    u = rng.uniform(-0.2, 1.2, (n, 2)) * [w * resolution, h * resolution]
    xy = np.array(origin[:2]) + u @ np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
    poses = np.column_stack([xy, rng.uniform(-math.pi, math.pi, n)])
    angles = np.sort(rng.uniform(-math.pi, math.pi, k))
    angles[: k // 4] = np.linspace(-math.pi / 2, math.pi / 2, k // 4)  # axis-aligned beams among them
    ranges = rng.uniform(0.0, max_range * 1.1, (n, k))
    ranges[rng.random((n, k)) < 0.05] = np.nan
    ranges[rng.random((n, k)) < 0.05] = max_range
    ranges[rng.random((n, k)) < 0.02] = -1.0
    return poses, angles, ranges


@pytest.mark.parametrize(
    "origin, alpha, clear_range",
    [((0.0, 0.0, 0.0), 0.0, 0.0), ((-1.3, 2.1, 0.0), 0.12, 1.5), ((0.7, -0.4, 3.14), 0.05, 0.8), ((1.0, 1.0, 0.4), 0.3, 0.0)],
)
def test_the_kernel_equals_the_reference_on_random_scans(origin, alpha, clear_range):
    rng = np.random.default_rng(7)
    shape, resolution, max_range = (37, 53), 0.1, 3.0
    model = ref.Model(alpha=alpha, clear_range=clear_range)
    start = rng.uniform(-0.5, 0.5, shape).astype(np.float32)  # integration adds to what is there
    expected = start
    grids = {threads: rangelib.LogOddsGrid(shape, resolution, origin, alpha=alpha, clear_range=clear_range)
             for threads in (1, 2, 3, 0)}
    for grid in grids.values():
        grid.logodds[:] = start
    for _ in range(3):  # three calls, each clamped at its end
        poses, angles, ranges = random_scans(rng, 12, 40, shape, resolution, origin, max_range)
        expected = ref.integrate(expected, resolution, origin, poses, angles, ranges, max_range, model)
        for threads, grid in grids.items():
            grid.integrate(poses, angles, ranges, max_range, threads=threads)
    for threads, grid in grids.items():
        assert np.array_equal(grid.logodds, expected), threads
    assert np.count_nonzero(expected != start) > 0.3 * expected.size


def test_one_scan_updates_a_cell_once_occupied_before_free():
    grid = rangelib.LogOddsGrid((10, 10), 1.0)
    # Two beams from (0.5, 0.5): one to x = 5.5 along +x, one along +x to 3.5: cell (0, 3) is both
    # passed (by the first) and hit (by the second); cells (0, 0..2) are passed by both.
    grid.integrate(np.array([[0.5, 0.5, 0.0]]), np.zeros(2), np.array([[5.0, 3.0]]), 100.0)
    l_occ, l_free = grid.params["l_occ"], grid.params["l_free"]
    np.testing.assert_allclose(grid.logodds[0, :6], [l_free] * 3 + [l_occ, l_free, l_occ], rtol=1e-6)
    assert np.all(grid.logodds[1:] == 0) and np.all(grid.logodds[0, 6:] == 0)


def test_clamping_and_readings_that_hit_nothing():
    grid = rangelib.LogOddsGrid((1, 10), 1.0, (0.0, -0.5, 0.0), clear_range=4.0)
    for _ in range(20):
        grid.integrate(np.zeros((1, 3)), np.zeros(2), np.array([[2.5, 50.0]]), 50.0)  # a hit and a no-hit
    # The hit cell 2 is occupied (clamped at l_max); the no-hit beam frees cells 0..3, not 2 (hit
    # in the same scan), and nothing past its clear range.
    assert grid.logodds[0, 2] == np.float32(3.5)
    assert np.all(grid.logodds[0, [0, 1, 3]] == np.float32(-2.0))
    assert np.all(grid.logodds[0, 4:] == 0)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="l_occ > l_0 > l_free"):
        rangelib.LogOddsGrid((4, 4), 0.1, l_occ=-1.0)
    with pytest.raises(ValueError, match="l_min <= l_0 <= l_max"):
        rangelib.LogOddsGrid((4, 4), 0.1, l_min=1.0)
    with pytest.raises(ValueError, match="at least one cell"):
        rangelib.LogOddsGrid((0, 4), 0.1)
    grid = rangelib.LogOddsGrid((4, 4), 0.1)
    with pytest.raises(ValueError, match=r"ranges must have shape \(N, K\) = \(2, 3\)"):
        grid.integrate(np.zeros((2, 3)), np.zeros(3), np.zeros((2, 2)), 1.0)
    with pytest.raises(ValueError, match="threads"):
        grid.integrate(np.zeros((1, 3)), np.zeros(1), np.zeros((1, 1)), 1.0, threads=-1)
    # Non-finite poses are skipped; the view keeps the grid alive.
    grid.integrate(np.full((1, 3), np.nan), np.zeros(1), np.ones((1, 1)), 1.0)
    view = rangelib.LogOddsGrid((2, 2), 1.0).logodds
    assert view.shape == (2, 2) and view.dtype == np.float32 and np.all(view == 0)
