"""Scan-fit measurements: agreement, the residual offset, and the local search around an estimate."""

from __future__ import annotations

import numpy as np
import rangelib
from drives import room_map

from localizer.io.cmu_log import CMU_LASER
from localizer.core.se2 import compose
from localizer.eval.scan_fit import ScanFit, search_grid
from localizer.core.se2 import laser_poses

POSES = np.array([[1.5, 3.0, 0.1], [4.0, 2.0, 2.0], [8.0, 5.0, -1.0], [2.5, 1.0, 0.7]])


def _scans(map, poses: np.ndarray) -> np.ndarray:
    caster = rangelib.Bresenham(map.grid, CMU_LASER.max_range)
    return np.array([caster.calc_range_repeat_angles(laser_poses(p, CMU_LASER.offset)[None], CMU_LASER.angles())[0] for p in poses])


def test_agreement_and_residual() -> None:
    map = room_map()
    ranges = _scans(map, POSES)
    fit = ScanFit(map, CMU_LASER.max_range, CMU_LASER.offset)
    exact = fit.measure(POSES, ranges, CMU_LASER.angles(), search_every=100)
    assert exact.share_of_scans(0.99) == 1.0 and abs(exact.median_residual) < 0.03
    # Readings 30 cm long (a map drawn with thick walls): few beams agree, the residual shows why.
    long = fit.measure(POSES, ranges + 0.3, CMU_LASER.angles(), search_every=100)
    assert np.median(long.agreement) < 0.2
    assert abs(long.median_residual - 0.3) < 0.03
    assert np.median(long.corrected_agreement) > 0.95


def test_local_search_finds_the_true_pose() -> None:
    map = room_map()
    ranges = _scans(map, POSES)
    offset = np.array([0.06, -0.04, np.deg2rad(1.0)])
    estimates = compose(POSES, offset)  # each estimate is off the true pose by `offset`
    fit = ScanFit(map, CMU_LASER.max_range, CMU_LASER.offset)
    report = fit.measure(estimates, ranges, CMU_LASER.angles(), search_every=1)
    # The grid pose that fits best brings each estimate back to its true pose (to a grid step).
    back = compose(estimates, report.best_offsets)
    assert np.abs(back[:, :2] - POSES[:, :2]).max() <= 0.021
    assert np.abs(back[:, 2] - POSES[:, 2]).max() <= np.deg2rad(0.51)
    assert report.median_offset_xy > 0.05
    # From the true poses, the search stays put.
    assert fit.measure(POSES, ranges, CMU_LASER.angles(), search_every=1).median_offset_xy == 0.0


def test_search_grid() -> None:
    grid = search_grid(0.02, 0.1, np.deg2rad(0.5), np.deg2rad(2.0))
    assert grid.shape == (11 * 11 * 9, 3)
    assert np.any(np.all(grid == 0, axis=1))


def test_best_agreement_is_what_the_map_allows() -> None:
    map = room_map()
    ranges = _scans(map, POSES)
    fit = ScanFit(map, CMU_LASER.max_range, CMU_LASER.offset)
    grid = search_grid(0.02, 0.1, np.deg2rad(0.5), np.deg2rad(2.0))
    off = compose(POSES, np.array([0.08, 0.06, np.deg2rad(1.5)]))  # estimates off the truth, inside the grid
    for estimate, scan, truth in zip(off, ranges, POSES):
        assert fit.agreement(estimate, scan, CMU_LASER.angles()) < 0.99
        assert fit.best_agreement(estimate, scan, CMU_LASER.angles(), grid) == fit.agreement(truth, scan, CMU_LASER.angles()) == 1.0
    # Readings all 30 cm long (walls drawn thick): no pose near the truth brings 70% within 20 cm.
    assert max(fit.best_agreement(p, r + 0.3, CMU_LASER.angles(), grid) for p, r in zip(POSES, ranges)) < 0.7
