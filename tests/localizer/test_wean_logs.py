"""The ``cmu-wean`` profile on the real Wean Hall logs, 3 seeds each (issue 5).

The profile, not the plain defaults: the Wean map misfits the scans by 15-25 cm, more than the
hit width the defaults derive from its 10 cm cells, and the profile holds the wide hit model
that the map needs (BENCHMARKS.md has both, and the likelihood field).

What holds for every seed (0, 1, 2) of both logs: global localization converges, every seed of
a log ends in the same place, and after convergence the trajectory runs inside the map's free
space and the scans fit the map as well as the map allows. Issue 5's own fit rule (70% of the
beams within 20 cm in 95% of the scans) is out of reach of any pose: the Wean map draws walls
~20 cm thicker than the scans see them (the median reading minus cast range), which a test
below shows instead (BENCHMARKS.md, "The Wean Hall logs").
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations

import numpy as np
import pytest
import rangelib

from localizer.core.se2 import laser_poses
from localizer.io.maps import load_map
from localizer.io.cmu_log import read_cmu_log
from localizer.replay import ReplayResult, replay as replay_records
from localizer.run_config import load_config
from localizer.eval.scan_fit import FitReport, ScanFit
from shared_data import DATA as SHARED

DATA = SHARED / "cmu-wean"
LOGS = ["robotdata1.log.gz", "robotdata2.log.gz"]
SEEDS = [0, 1, 2]
SAME_PLACE = 0.5  # metres between the final poses of any two seeds
# The map-capped fit: once the median residual (the walls' extra thickness) is taken off the
# readings, the median scan has 0.46-0.61 of its beams within 20 cm (10 seeds each log).
MIN_CORRECTED_AGREEMENT = 0.4


@lru_cache(maxsize=None)
def wean():
    return load_map(DATA / "wean.dat.gz")


@lru_cache(maxsize=None)
def caster():
    """The profile's ray caster on the Wean map, built once for every replay."""
    config = load_config(None, "cmu-wean")
    cap = config.filter.scan.range_cap(config.laser.max_range)
    return config.filter.ray_casting.make_caster(wean().grid, cap)


@lru_cache(maxsize=None)
def replay(log: str, seed: int) -> ReplayResult:
    """One replay of the profile per (log, seed), shared by the tests below."""
    config = load_config(None, "cmu-wean").with_filter(seed=seed)
    with read_cmu_log(DATA / log, laser=config.laser) as records:
        return replay_records(wean(), records, config.filter, convergence=config.convergence, caster=caster())


@lru_cache(maxsize=None)
def fit(log: str, seed: int) -> FitReport:
    result = replay(log, seed)
    return ScanFit(wean(), result.max_range, result.laser_offset).measure(
        result.poses, result.ranges, result.angles, first=result.converged_scan, search_every=20
    )


@pytest.mark.slow
@pytest.mark.parametrize("log", LOGS)
def test_every_seed_converges_to_one_place(log: str) -> None:
    results = [replay(log, seed) for seed in SEEDS]
    assert all(result.converged for result in results)
    finals = [result.estimate.pose[:2] for result in results]
    assert max(np.hypot(*(a - b)) for a, b in combinations(finals, 2)) < SAME_PLACE


@pytest.mark.slow
@pytest.mark.parametrize("log", LOGS)
@pytest.mark.parametrize("seed", SEEDS)
def test_trajectory_runs_inside_free_space_and_fits(log: str, seed: int) -> None:
    result = replay(log, seed)
    assert result.scans > 500 and len(result.update_seconds) > 100
    assert result.converged
    after = result.poses[result.converged_scan :]
    assert wean().is_free(after[:, :2]).mean() >= 0.95
    assert np.median(fit(log, seed).corrected_agreement) >= MIN_CORRECTED_AGREEMENT


@pytest.mark.slow
@pytest.mark.parametrize("log", LOGS)
def test_the_maps_thick_walls_make_the_readings_long(log: str) -> None:
    """The scans read ~20 cm beyond wean.dat's walls: without that median residual most beams agree."""
    report = fit(log, 0)
    assert 0.1 < report.median_residual < 0.3  # readings ~20 cm longer than the map's walls
    assert np.median(report.corrected_agreement) > np.median(report.agreement) + 0.1


# Where the seeds agree is not yet the right place: every seed could settle in an aliased doorway.
# The scans of the stretch the filter holds to the end (every EVERY-th) must fit the map at their
# estimates better than at any rigid shift of that stretch up to ALIAS_REACH (beyond the 6 m of the
# doorway the issue names), LEAST_SHIFT or more away. (Measured: the estimates fit 0.45-0.54 of
# the beams, the best shift 0.36-0.46, on robotdata1 the doorway 6 m west; BENCHMARKS.md.)
EVERY = 5
ALIAS_REACH, SHIFT_STEP, LEAST_SHIFT = 8.0, 0.25, 1.0


def stretch_fit(result: ReplayResult, shifts: np.ndarray, offset: float) -> np.ndarray:
    """Share (G,) of the beams of the stable stretch's scans (non-saturated) within 20 cm of the
    range cast from their estimates moved by each map-frame shift (G, 2), readings less ``offset``
    metres (the map's wall thickness): the test's own cast, by exact ray marching."""
    caster = rangelib.RayMarching(wean().grid, float(result.max_range))
    scans = np.arange(result.stable_scan, result.scans, EVERY)
    shares = np.zeros(len(shifts))
    for pose, reading in zip(result.poses[scans], result.ranges[scans]):
        hit = np.isfinite(reading) & (reading < result.max_range)
        moved = np.column_stack([pose[0] + shifts[:, 0], pose[1] + shifts[:, 1], np.full(len(shifts), pose[2])])
        cast = caster.calc_range_repeat_angles(np.ascontiguousarray(laser_poses(moved, result.laser_offset)),
                                               np.ascontiguousarray(result.angles[hit]))
        shares += np.mean(np.abs(reading[hit] - offset - cast) <= 0.2, axis=1)
    return shares / len(scans)


@pytest.mark.slow
@pytest.mark.parametrize("log", LOGS)
@pytest.mark.parametrize("seed", SEEDS)
def test_the_estimates_are_where_the_scans_fit_best(log: str, seed: int) -> None:
    result = replay(log, seed)
    assert result.stable_scan is not None
    axis = np.arange(-ALIAS_REACH, ALIAS_REACH + SHIFT_STEP / 2, SHIFT_STEP)
    shifts = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    away = shifts[np.hypot(shifts[:, 0], shifts[:, 1]) >= LEAST_SHIFT]
    shares = stretch_fit(result, np.vstack([np.zeros((1, 2)), away]), fit(log, seed).median_residual)
    # (How well the place fits is the test above's; here: no place a metre or more away fits as well.)
    assert shares[0] > shares[1:].max(), f"a shift of {away[np.argmax(shares[1:])]} m fits better"
