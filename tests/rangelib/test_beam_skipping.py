"""AMCL's beam skipping in the likelihood field kernel, against AMCL's rule written in numpy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

import rangelib
from lf_levels import assert_within_levels, surface_distance

PARAMS = dict(sigma_hit=0.2, z_hit=0.9, z_rand=0.1, range_max=6.0)
RES, ORIGIN, MAX_DIST = 0.1, (1.0, -2.0, 0.3), 1.0


def room(shape=(60, 70), seed=0):
    """A walled room with a few random blocks (origin rotated and offset)."""
    rng = np.random.default_rng(seed)
    occ = np.zeros(shape, bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for _ in range(10):
        r, c = rng.integers(2, shape[0] - 6), rng.integers(2, shape[1] - 6)
        occ[r : r + rng.integers(1, 5), c : c + rng.integers(1, 5)] = True
    return occ


def cell_field(occ):
    """Distance of each cell to the obstacles' surface, metres, capped at MAX_DIST (scipy)."""
    return np.minimum(surface_distance(occ) * RES, MAX_DIST)


def endpoint_distances(poses, angles, ranges, field):
    """(N, K_used) distances of the used beams' endpoints: their cell's, MAX_DIST off the grid."""
    with np.errstate(invalid="ignore"):
        used = (ranges >= 0) & (ranges < PARAMS["range_max"])
    a, r = angles[used], ranges[used]
    heading = poses[:, 2:3] + a[None, :]
    ex, ey = poses[:, :1] + r * np.cos(heading), poses[:, 1:2] + r * np.sin(heading)
    ox, oy, yaw = ORIGIN
    c, s = np.cos(yaw), np.sin(yaw)
    u, v = (c * (ex - ox) + s * (ey - oy)) / RES, (-s * (ex - ox) + c * (ey - oy)) / RES
    h, w = field.shape
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    col, row = np.where(inside, u, 0).astype(int), np.where(inside, v, 0).astype(int)
    return np.where(inside, field[row, col], MAX_DIST), used


def amcl_reference(poses, angles, ranges, field, distance, threshold, error_threshold):
    """AMCL's LikelihoodFieldModelProb with do_beamskip, over the used beams: (log weights, skipped (K,))."""
    d, used = endpoint_distances(poses, angles, ranges, field)
    sigma, z_hit, z_rand, range_max = (PARAMS[k] for k in ("sigma_hit", "z_hit", "z_rand", "range_max"))
    p = z_hit * np.exp(-(d**2) / (2 * sigma**2)) / (np.sqrt(2 * np.pi) * sigma) + z_rand / range_max
    explained = d < min(distance, MAX_DIST)
    keep = explained.sum(axis=0) / len(poses) > threshold
    skipped_count = int((~keep).sum())
    if skipped_count >= error_threshold * keep.size:  # the filter is probably lost: keep all
        keep[:] = True
    skipped = np.zeros(angles.shape, bool)
    skipped[np.flatnonzero(used)] = ~keep
    return np.log(p)[:, keep].sum(axis=1), skipped


def scan_and_cloud(rng, occ, n=300, k=90, spread=0.3):
    """A cloud around a pose inside the room and a scan with a few unusable readings."""
    h, w = occ.shape
    free = np.argwhere(ndimage.binary_erosion(~occ, iterations=3))
    r, c = free[rng.integers(len(free))]
    centre = np.asarray(rangelib.OccupancyGrid(occ, RES, ORIGIN).cell_to_world(np.array([[c + 0.5, r + 0.5]])))[0]
    poses = np.c_[centre + rng.normal(0, spread, (n, 2)), rng.uniform(-np.pi, np.pi, n)]
    angles = np.linspace(-np.pi, np.pi, k, endpoint=False)
    ranges = rng.uniform(0.1, 1.1 * PARAMS["range_max"], k)
    ranges[rng.integers(0, k, 4)] = np.nan
    return poses, angles, ranges


@pytest.fixture(scope="module")
def world():
    occ = room()
    grid = rangelib.OccupancyGrid(occ, RES, ORIGIN)
    return occ, cell_field(occ), rangelib.LikelihoodField(grid, MAX_DIST)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("skip", [(0.5, 0.3, 0.9), (0.3, 0.1, 0.95), (0.8, 0.6, 1.0), (0.2, 0.05, 0.5)])
def test_random_clouds_match_amcls_rule(world, seed, skip):
    occ, field, lf = world
    rng = np.random.default_rng(seed)
    poses, angles, ranges = scan_and_cloud(rng, occ, spread=rng.uniform(0.05, 1.0))
    expected, expected_skipped = amcl_reference(poses, angles, ranges, field, *skip)
    skipped = np.ones(len(angles), bool)
    got = lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=skip, skipped=skipped)
    np.testing.assert_array_equal(skipped, expected_skipped)
    assert_within_levels(got, expected, np.where(skipped, np.nan, ranges), MAX_DIST, **PARAMS)
    # The weights are the plain likelihood field's over the kept beams, to the bit.
    kept = ranges.copy()
    kept[skipped] = np.nan
    np.testing.assert_array_equal(got, lf.eval_sensor_model(poses, angles, kept, **PARAMS))


def test_some_cases_skip_beams_and_some_fall_back(world):
    """The random cases above are not vacuous: beams are skipped, and the fallback happens."""
    occ, field, lf = world
    rng = np.random.default_rng(3)
    poses, angles, ranges = scan_and_cloud(rng, occ, spread=0.2)
    skipped = np.zeros(len(angles), bool)
    lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=(0.5, 0.3, 1.0), skipped=skipped)
    assert 0 < skipped.sum() < np.isfinite(ranges).sum()
    # An error threshold just at the skipped share: AMCL's fallback keeps every beam.
    with np.errstate(invalid="ignore"):
        share = skipped.sum() / ((ranges >= 0) & (ranges < PARAMS["range_max"])).sum() - 1e-9
    fallback = np.ones(len(angles), bool)
    got = lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=(0.5, 0.3, share), skipped=fallback)
    assert not fallback.any()
    np.testing.assert_array_equal(got, lf.eval_sensor_model(poses, angles, ranges, **PARAMS))
    expected, _ = amcl_reference(poses, angles, ranges, field, 0.5, 0.3, share)
    assert_within_levels(got, expected, ranges, MAX_DIST, **PARAMS)


def test_unmapped_box_beams_are_skipped_for_a_tracking_cloud():
    occ = np.zeros((80, 80), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    origin = (0.0, 0.0, 0.0)
    mapped = rangelib.OccupancyGrid(occ, RES, origin)
    world = occ.copy()
    world[35:45, 55:60] = True  # a box the map does not have, 1.5 m ahead of the robot
    truth = np.array([4.05, 4.05, 0.0])
    angles = np.linspace(-np.pi, np.pi, 180, endpoint=False)
    caster = rangelib.Bresenham(rangelib.OccupancyGrid(world, RES, origin), max_range=PARAMS["range_max"])
    ranges = caster.calc_range_repeat_angles(truth[None, :], angles)[0].astype(float)
    free_ranges = rangelib.Bresenham(mapped, max_range=PARAMS["range_max"]).calc_range_repeat_angles(truth[None, :], angles)[0]
    blocked = ranges < free_ranges - 0.3  # the beams that end on the box
    assert 5 < blocked.sum() < 40
    rng = np.random.default_rng(0)
    cloud = np.c_[truth[:2] + rng.normal(0, 0.05, (500, 2)), rng.normal(0, 0.02, 500)]
    lf = rangelib.LikelihoodField(mapped, MAX_DIST)
    skipped = np.zeros(len(angles), bool)
    got = lf.eval_sensor_model(cloud, angles, ranges, **PARAMS, beam_skip=(0.5, 0.3, 0.9), skipped=skipped)
    assert skipped[blocked].all()
    assert skipped.sum() <= blocked.sum() + 2  # the walls' beams are kept
    others = np.where(skipped, np.nan, ranges)
    np.testing.assert_array_equal(got, lf.eval_sensor_model(cloud, angles, others, **PARAMS))
    # Skipping the box's beams lifts the cloud: each of its particles now scores better.
    assert (got > lf.eval_sensor_model(cloud, angles, ranges, **PARAMS)).all()


@pytest.mark.parametrize("seed", range(3))
def test_thread_count_does_not_change_anything(world, seed):
    occ, _, lf = world
    rng = np.random.default_rng(10 + seed)
    poses, angles, ranges = scan_and_cloud(rng, occ, n=5000, spread=0.4)
    poses[::97] = np.nan  # non-finite poses count in N and explain nothing
    results = []
    for threads in (1, 2, 3, 7, 0):
        skipped = np.zeros(len(angles), bool)
        w = lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=(0.5, 0.3, 0.9), skipped=skipped, threads=threads)
        results.append((w, skipped))
    for w, skipped in results[1:]:
        np.testing.assert_array_equal(w, results[0][0])
        np.testing.assert_array_equal(skipped, results[0][1])
    assert np.isnan(results[0][0][::97]).all() and np.isfinite(results[0][0][1::97]).all()


def test_edge_cases(world):
    occ, _, lf = world
    rng = np.random.default_rng(5)
    poses, angles, ranges = scan_and_cloud(rng, occ)
    skipped = np.ones(len(angles), bool)
    # No poses: nothing to weigh, nothing skipped.
    assert lf.eval_sensor_model(np.zeros((0, 3)), angles, ranges, **PARAMS, beam_skip=(0.5, 0.3, 0.9), skipped=skipped).shape == (0,)
    assert not skipped.any()
    # Without beam_skip, `skipped` is all False and the weights are the plain ones.
    skipped[:] = True
    plain = lf.eval_sensor_model(poses, angles, ranges, **PARAMS, skipped=skipped)
    assert not skipped.any()
    np.testing.assert_array_equal(plain, lf.eval_sensor_model(poses, angles, ranges, **PARAMS))
    # Threshold 1: no beam can be explained by more than every pose, so all would go: fallback.
    np.testing.assert_array_equal(lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=(0.5, 1.0, 1.0)), plain)
    # A non-finite angle of a used beam: every weight NaN, as without skipping.
    bad = angles.copy()
    bad[np.flatnonzero(np.nan_to_num(ranges, nan=np.inf) < PARAMS["range_max"])[0]] = np.nan
    assert np.isnan(lf.eval_sensor_model(poses, bad, ranges, **PARAMS, beam_skip=(0.5, 0.3, 0.9))).all()


@pytest.mark.parametrize(
    "skip, message",
    [
        ((-0.1, 0.3, 0.9), "beam_skip_distance"),
        ((np.nan, 0.3, 0.9), "beam_skip_distance"),
        ((np.inf, 0.3, 0.9), "beam_skip_distance"),
        ((0.5, -0.01, 0.9), "beam_skip_threshold"),
        ((0.5, 1.5, 0.9), "beam_skip_threshold"),
        ((0.5, np.nan, 0.9), "beam_skip_threshold"),
        ((0.5, 0.3, 1.01), "beam_skip_error_threshold"),
        ((0.5, 0.3, np.nan), "beam_skip_error_threshold"),
    ],
)
def test_bad_parameters_are_clear_errors(world, skip, message):
    _, _, lf = world
    with pytest.raises(ValueError, match=message):
        lf.eval_sensor_model(np.zeros((1, 3)), [0.0], [1.0], **PARAMS, beam_skip=skip)


def test_bad_skipped_arrays_are_errors(world):
    _, _, lf = world
    args = (np.zeros((1, 3)), [0.0, 0.1], [1.0, 2.0])
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        lf.eval_sensor_model(*args, **PARAMS, beam_skip=(0.5, 0.3, 0.9), skipped=np.zeros(3, bool))
    with pytest.raises(TypeError, match="bool"):
        lf.eval_sensor_model(*args, **PARAMS, beam_skip=(0.5, 0.3, 0.9), skipped=np.zeros(2, np.uint8))
