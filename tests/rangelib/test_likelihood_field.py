"""The likelihood field: distances to the surface against scipy's EDT and by brute force,
weights against a numpy reference, and the best pose of noiseless scans at the truth."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
import rangelib

from grids import walled_blocks
from lf_levels import assert_within_levels, half_level, log_p, surface_distance
from shared_data import DATA

BASEMENT = DATA / "mit-stata" / "basement_fixed.map.yaml"
PARAMS = dict(sigma_hit=0.2, z_hit=0.9, z_rand=0.1, range_max=8.0)


def synthetic(seed: int = 0, shape=(40, 50)):
    """A small grid with a border wall, random blocks and a rotated, offset origin."""
    occ = walled_blocks(shape, seed, blocks=12, largest=5)
    occ[5:15, 5:15] = False  # an open area, so distances reach the cap
    unknown = np.zeros(shape, bool)
    unknown[20:30, 30:45] = True
    return occ, unknown, 0.1, (1.0, -2.0, 0.3)


def world_to_cell(points, resolution, origin):
    """(u, v) continuous cell coordinates of world points (..., 2), written out here."""
    ox, oy, yaw = origin
    dx, dy = points[..., 0] - ox, points[..., 1] - oy
    c, s = np.cos(yaw), np.sin(yaw)
    return (c * dx + s * dy) / resolution, (-s * dx + c * dy) / resolution


def reference_field(occ, resolution, max_dist, unknown=None):
    d = np.minimum(surface_distance(occ) * resolution, max_dist)
    if unknown is not None:
        d[unknown & ~occ] = max_dist
    return d


def reference_distance(points, field, resolution, origin, max_dist):
    """The field at each point's cell (floor), max_dist off the grid, NaN if not finite."""
    u, v = world_to_cell(points, resolution, origin)
    h, w = field.shape
    with np.errstate(invalid="ignore"):
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    col, row = np.where(inside, u, 0).astype(int), np.where(inside, v, 0).astype(int)
    d = np.where(inside, field[row, col], max_dist)
    return np.where(np.isfinite(points).all(axis=-1), d, np.nan)


def reference_weights(poses, angles, ranges, field, resolution, origin, max_dist, *, sigma_hit, z_hit, z_rand,
                      range_max, laser_pose=(0.0, 0.0, 0.0), squash=1.0, log=True):
    """Probabilistic Robotics table 6.3 in numpy: the product over beams of z_hit N + z_rand / range_max."""
    with np.errstate(invalid="ignore"):
        used = (ranges >= 0) & (ranges < range_max)
    a, r = angles[used], ranges[used]
    x, y, th = poses[:, 0], poses[:, 1], poses[:, 2]
    lx = x + np.cos(th) * laser_pose[0] - np.sin(th) * laser_pose[1]
    ly = y + np.sin(th) * laser_pose[0] + np.cos(th) * laser_pose[1]
    heading = (th + laser_pose[2])[:, None] + a[None, :]
    ends = np.stack([lx[:, None] + r * np.cos(heading), ly[:, None] + r * np.sin(heading)], axis=-1)
    d = reference_distance(ends, field, resolution, origin, max_dist)
    p = z_hit * np.exp(-(d**2) / (2 * sigma_hit**2)) / (np.sqrt(2 * np.pi) * sigma_hit) + z_rand / range_max
    with np.errstate(divide="ignore"):
        ll = squash * np.log(p).sum(axis=1)
    ll = np.where(np.isfinite(poses).all(axis=1), ll, np.nan)
    if not np.isfinite(a).all():
        ll[:] = np.nan
    return ll if log else np.exp(ll)


def random_scan(rng, k, range_max):
    angles = np.sort(rng.uniform(-np.pi, np.pi, k))
    ranges = rng.uniform(0.0, 1.2 * range_max, k)  # some beyond range_max: skipped
    ranges[rng.integers(0, k, 3)] = np.nan
    ranges[rng.integers(0, k, 1)] = np.inf
    ranges[rng.integers(0, k, 1)] = range_max
    return angles, ranges


def random_poses(rng, n, occ, resolution, origin, margin=3):
    """Poses over the grid's rectangle and a few cells beyond it, headings uniform."""
    h, w = occ.shape
    u, v = rng.uniform(-margin, w + margin, n), rng.uniform(-margin, h + margin, n)
    ox, oy, yaw = origin
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = ox + resolution * (c * u - s * v), oy + resolution * (s * u + c * v)
    return np.c_[x, y, rng.uniform(-np.pi, np.pi, n)]


@pytest.fixture(scope="module")
def small():
    occ, unknown, res, origin = synthetic()
    return occ, unknown, res, origin, rangelib.OccupancyGrid(occ, res, origin)


@pytest.fixture(scope="module")
def basement(basement_map):
    m = basement_map
    # Only the occupied cells are obstacles here, so that the unknown mask has cells to act on.
    return m, rangelib.OccupancyGrid(m.occupied, m.resolution, m.origin)


@pytest.mark.parametrize("max_dist", [0.05, 0.35, 2.0, 25.0])
@pytest.mark.parametrize("with_unknown", [False, True])
def test_distance_is_the_reference_at_each_cell(small, max_dist, with_unknown):
    occ, unknown, res, origin, grid = small
    mask = unknown if with_unknown else None
    lf = rangelib.LikelihoodField(grid, max_dist=max_dist, unknown=mask)
    assert lf.max_dist == max_dist and lf.unknown_is_far == with_unknown and lf.grid is not None
    h, w = occ.shape
    rows, cols = np.mgrid[0:h, 0:w]
    cx, cy = (cols + 0.5).ravel(), (rows + 0.5).ravel()
    centres = np.asarray(grid.cell_to_world(np.c_[cx, cy]))
    expected = reference_field(occ, res, max_dist, mask).ravel()
    np.testing.assert_allclose(lf.distance(centres), expected, rtol=1e-15, atol=0)
    assert lf.memory_bytes == 2 * ((h + 2) * (w + 2) + 1)


def test_distance_random_points_off_map_and_non_finite(small):
    occ, unknown, res, origin, grid = small
    lf = rangelib.LikelihoodField(grid, 0.7)
    rng = np.random.default_rng(1)
    pts = random_poses(rng, 2000, occ, res, origin, margin=20)[:, :2]
    pts[:5] = [np.nan, 0.0], [0.0, np.inf], [1e300, 1e300], [-1e300, 5.0], [np.nan, np.nan]
    expected = reference_distance(pts, reference_field(occ, res, 0.7), res, origin, 0.7)
    got = lf.distance(pts)
    np.testing.assert_allclose(got, expected, rtol=1e-15, atol=0)
    assert np.isnan(got[[0, 1, 4]]).all() and (got[[2, 3]] == 0.7).all()
    assert lf.distance(np.zeros((0, 2))).shape == (0,)


@pytest.mark.parametrize("with_unknown", [False, True])
@pytest.mark.parametrize("log", [True, False])
def test_weights_match_the_numpy_reference(small, with_unknown, log):
    occ, unknown, res, origin, grid = small
    mask = unknown if with_unknown else None
    lf = rangelib.LikelihoodField(grid, 0.5, unknown=mask)
    rng = np.random.default_rng(2)
    poses = random_poses(rng, 301, occ, res, origin)
    poses[:3] = [np.nan, 1.0, 0.0], [1.0, np.inf, 0.0], [1.0, 2.0, np.nan]
    poses[3:7, 2] += [2e6, -3e4, 99999.0, -1e5]  # headings far from 0 (both sine-cosine paths)
    angles, ranges = random_scan(rng, 37, 3.0)
    kw = dict(PARAMS, range_max=3.0, laser_pose=(0.2, -0.05, 0.1), squash=0.5, log=log)
    got = lf.eval_sensor_model(poses, angles, ranges, **kw)
    expected = reference_weights(poses, angles, ranges, reference_field(occ, res, 0.5, mask), res, origin, 0.5, **kw)
    assert np.isnan(got[:3]).all()
    assert_within_levels(got, expected, ranges, 0.5, **kw)


@settings(max_examples=40, deadline=None)
@given(
    sigma=st.floats(0.01, 2.0), z_hit=st.floats(0.0, 1.0), z_rand=st.floats(1e-3, 1.0),
    range_max=st.floats(0.5, 10.0), squash=st.floats(0.01, 2.0), max_dist=st.floats(0.05, 3.0),
    laser=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-4, 4)), seed=st.integers(0, 2**32 - 1),
)
def test_weights_match_the_reference_for_any_parameters(small, sigma, z_hit, z_rand, range_max, squash, max_dist,
                                                        laser, seed):
    occ, unknown, res, origin, grid = small
    lf = rangelib.LikelihoodField(grid, max_dist)
    rng = np.random.default_rng(seed)
    poses = random_poses(rng, 40, occ, res, origin)
    angles, ranges = random_scan(rng, 25, range_max)
    kw = dict(sigma_hit=sigma, z_hit=z_hit, z_rand=z_rand, range_max=range_max, laser_pose=laser, squash=squash)
    got = lf.eval_sensor_model(poses, angles, ranges, **kw)
    expected = reference_weights(poses, angles, ranges, reference_field(occ, res, max_dist), res, origin, max_dist, **kw)
    assert_within_levels(got, expected, ranges, max_dist, **kw)


def test_basement_tracking_cloud_with_and_without_unknown(basement):
    m, grid = basement
    rng = np.random.default_rng(3)
    pose = np.array([-20.0, -0.6, np.pi])
    poses = pose + rng.normal(0, 1, (500, 3)) * [0.5, 0.5, 0.4]
    angles = np.linspace(-3 * np.pi / 4, 3 * np.pi / 4, 60)
    scan = rangelib.Bresenham(grid, 20.0).calc_range_repeat_angles(pose[None], angles, out=np.empty((1, 60)))[0]
    kw = dict(sigma_hit=0.2, z_hit=0.95, z_rand=0.05, range_max=20.0, laser_pose=(0.25, 0.0, 0.0), squash=1 / 60)
    for mask in (None, m.unknown):
        lf = rangelib.LikelihoodField(grid, 2.0, unknown=mask)
        field = reference_field(m.occupied, m.resolution, 2.0, mask)
        got = lf.eval_sensor_model(poses, angles, scan, **kw)
        expected = reference_weights(poses, angles, scan, field, m.resolution, grid.origin, 2.0, **kw)
        assert_within_levels(got, expected, scan, 2.0, **kw)


def test_threads_do_not_change_a_bit(basement):
    m, grid = basement
    lf = rangelib.LikelihoodField(grid, 2.0, unknown=m.unknown)
    rng = np.random.default_rng(4)
    poses = np.array([-20.0, -0.6, np.pi]) + rng.normal(0, 1, (5003, 3)) * [2.0, 2.0, 1.0]
    angles, ranges = random_scan(rng, 61, 20.0)
    runs = [lf.eval_sensor_model(poses, angles, ranges, **dict(PARAMS, range_max=20.0), threads=t) for t in (1, 2, 3, 8, 0)]
    for r in runs[1:]:
        np.testing.assert_array_equal(r, runs[0])


def test_log_false_is_exp_of_log_and_out_is_filled(small):
    occ, unknown, res, origin, grid = small
    lf = rangelib.LikelihoodField(grid, 0.5)
    rng = np.random.default_rng(5)
    poses = random_poses(rng, 100, occ, res, origin)
    angles, ranges = random_scan(rng, 30, 3.0)
    kw = dict(PARAMS, range_max=3.0, squash=0.1)
    logs = lf.eval_sensor_model(poses, angles, ranges, **kw)
    np.testing.assert_allclose(lf.eval_sensor_model(poses, angles, ranges, log=False, **kw), np.exp(logs), rtol=1e-14)
    out = np.full(100, -1.0)
    assert lf.eval_sensor_model(poses, angles, ranges, out=out, **kw) is out
    np.testing.assert_array_equal(out, logs)
    assert lf.eval_sensor_model(np.zeros((0, 3)), angles, ranges, **kw).shape == (0,)


def test_skipped_beams_and_non_finite_angles(small):
    occ, unknown, res, origin, grid = small
    lf = rangelib.LikelihoodField(grid, 0.5)
    poses = np.array([[2.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    skipped = np.array([np.nan, np.inf, -np.inf, -0.1, 3.0, 4.0])  # none in [0, range_max = 3)
    angles = np.linspace(-1, 1, 6)
    w = lf.eval_sensor_model(poses, angles, skipped, **dict(PARAMS, range_max=3.0))
    assert w[0] == 0.0 and np.isnan(w[1])
    # A non-finite angle of a skipped beam does not matter; of a used beam it makes every weight NaN.
    ranges = np.array([np.nan, 1.0, 1.5])
    ok = lf.eval_sensor_model(poses, [np.nan, 0.1, 0.2], ranges, **dict(PARAMS, range_max=3.0))
    assert np.isfinite(ok[0])
    bad = lf.eval_sensor_model(poses, [0.0, np.inf, 0.2], ranges, **dict(PARAMS, range_max=3.0))
    assert np.isnan(bad).all()


def test_endpoints_off_the_map_and_in_unknown_cells_are_at_max_dist():
    occ = np.zeros((10, 10), bool)
    occ[5, 5] = True
    unknown = np.zeros_like(occ)
    unknown[5, 7] = True
    grid = rangelib.OccupancyGrid(occ, 1.0)
    kw = dict(sigma_hit=1.0, z_hit=1.0, z_rand=0.0, range_max=100.0)
    far = np.log(np.exp(-(3.0**2) / 2) / np.sqrt(2 * np.pi))
    for mask, d in ((None, 1.5), (unknown, 3.0)):  # 1.5: to the face of cell (5, 5)
        lf = rangelib.LikelihoodField(grid, 3.0, unknown=mask)
        # From the centre of cell (5, 7): a beam of length 0 stays there; one of 50 m leaves the map.
        w = lf.eval_sensor_model([[7.5, 5.5, 0.0]], [0.0, 0.0], [0.0, 50.0], **kw)[0]
        near = np.log(np.exp(-(d**2) / 2) / np.sqrt(2 * np.pi))
        assert w == pytest.approx(near + far, abs=2 * half_level(3.0, **kw))


def bad_eval_cases():
    poses, angles, ranges = np.zeros((4, 3)), np.zeros(5), np.ones(5)
    base = dict(poses=poses, angles=angles, ranges=ranges, **PARAMS)
    cases = [dict(sigma_hit=v) for v in (0.0, -1.0, np.nan, np.inf)]
    cases += [dict(z_hit=v) for v in (-0.1, np.nan, np.inf)] + [dict(z_rand=v) for v in (-1.0, np.nan)]
    cases += [dict(range_max=v) for v in (0.0, -2.0, np.nan, np.inf)] + [dict(z_hit=0.0, z_rand=0.0)]
    cases += [dict(squash=v) for v in (0.0, -1.0, np.nan)] + [dict(threads=-1)]
    cases += [dict(laser_pose=(np.nan, 0.0, 0.0)), dict(laser_pose=(0.0, 0.0, np.inf))]
    cases += [dict(ranges=np.ones(6)), dict(ranges=np.ones((5, 1))), dict(angles=np.zeros((5, 2)))]
    cases += [dict(poses=np.zeros((4, 2))), dict(poses=np.zeros(3)), dict(poses=np.zeros((2, 3, 1)))]
    cases += [dict(out=np.zeros(3)), dict(out=np.zeros((4, 1))), dict(out=np.zeros(8)[::2])]
    return [dict(base, **c) for c in cases]


@pytest.mark.parametrize("kwargs", bad_eval_cases())
def test_bad_eval_input_is_a_value_error(small, kwargs):
    lf = rangelib.LikelihoodField(small[4], 0.5)
    with pytest.raises(ValueError, match=r"sigma_hit|z_hit|z_rand|range_max|squash|threads|laser_pose|ranges|angles|poses|out"):
        lf.eval_sensor_model(**kwargs)


def test_an_out_of_another_dtype_is_a_type_error_as_for_the_beam_model(small):
    lf = rangelib.LikelihoodField(small[4], 0.5)
    with pytest.raises(TypeError, match="out must be a float64 array"):
        lf.eval_sensor_model(np.zeros((4, 3)), np.zeros(5), np.ones(5), **PARAMS, out=np.zeros(4, np.float32))


@pytest.mark.parametrize("max_dist", [0.0, -1.0, np.nan, np.inf, 25.6 * 1.01])
def test_bad_max_dist_is_a_value_error(small, max_dist):
    with pytest.raises(ValueError, match="max_dist"):
        rangelib.LikelihoodField(small[4], max_dist)


def test_bad_unknown_mask_and_points(small):
    grid = small[4]
    with pytest.raises(ValueError, match="unknown"):
        rangelib.LikelihoodField(grid, 1.0, unknown=np.zeros((3, 3), bool))
    lf = rangelib.LikelihoodField(grid, 1.0)
    for pts in (np.zeros(2), np.zeros((3, 3))):
        with pytest.raises(ValueError, match="points"):
            lf.distance(pts)


def one_beam_weights(lf, grid, distances_cells, kw):
    """The weight of a single beam from the left of a wall at each distance (cells) from it."""
    res = grid.resolution
    poses = np.array([[res * 0.5, res * (grid.shape[0] // 2 + 0.5), 0.0]])
    wall = grid.shape[1] - 1  # the occupied column
    return np.array([lf.eval_sensor_model(poses, [0.0], [res * (wall - d)], **kw)[0] for d in distances_cells])


@pytest.mark.parametrize("kw", [dict(sigma_hit=0.1, z_hit=0.9, z_rand=0.1, range_max=21.0),
                                dict(sigma_hit=0.02, z_hit=1.0, z_rand=0.0, range_max=30.0)])
def test_a_beam_is_within_half_a_level_of_its_log_p_and_on_a_level(kw):
    """Each beam's log p is one of 65536 evenly spaced levels from log p(max_dist) to log p(0),
    the nearest: never off by more than half a level. With z_rand = 0 and sigma 2 cm, p at 2 m
    underflows: floored at the smallest normal double, every level stays finite."""
    occ = np.zeros((5, 60), bool)
    occ[:, -1] = True
    grid = rangelib.OccupancyGrid(occ, 0.05)
    lf = rangelib.LikelihoodField(grid, 2.0)
    cells = np.arange(0, 50)
    got = one_beam_weights(lf, grid, cells, kw)
    # The wall is the grid's last column: its centre is half a cell from either face.
    expected = log_p(np.minimum(np.abs(cells - 0.5) * 0.05, 2.0), **kw)
    half = half_level(2.0, **kw)
    assert np.isfinite(got).all()
    assert np.abs(got - expected).max() <= half * (1 + 1e-9)
    lo, step = log_p(2.0, **kw), 2 * half
    level = (got - lo) / step
    np.testing.assert_allclose(level, np.round(level), rtol=0, atol=1e-6)
    assert np.abs(got - expected).max() > half / 4  # the quantization is there, not a no-op


def test_the_levels_follow_the_parameters_cached_or_not(small):
    """A second parameter set gets its own levels, and going back gives the first call's bits."""
    occ, unknown, res, origin, grid = small
    rng = np.random.default_rng(11)
    poses = random_poses(rng, 200, occ, res, origin)
    angles, ranges = random_scan(rng, 40, 3.0)
    a = dict(PARAMS, range_max=3.0)
    b = dict(sigma_hit=0.05, z_hit=0.5, z_rand=0.5, range_max=3.0)
    lf = rangelib.LikelihoodField(grid, 0.5)
    distances_only = lf.memory_bytes
    first = lf.eval_sensor_model(poses, angles, ranges, **a)
    assert lf.memory_bytes == 2 * distances_only  # the levels: 2 bytes a cell more
    other = lf.eval_sensor_model(poses, angles, ranges, **b)
    np.testing.assert_array_equal(other, rangelib.LikelihoodField(grid, 0.5).eval_sensor_model(poses, angles, ranges, **b))
    np.testing.assert_array_equal(lf.eval_sensor_model(poses, angles, ranges, **a), first)
    field = reference_field(occ, res, 0.5)
    assert_within_levels(other, reference_weights(poses, angles, ranges, field, res, origin, 0.5, **b), ranges, 0.5, **b)


def test_more_beams_than_one_pass_adds_up(small):
    """70,000 beams: the level sums go past one pass of 65,536 beams' 32-bit sums, still right."""
    occ, unknown, res, origin, grid = small
    lf = rangelib.LikelihoodField(grid, 0.5)
    rng = np.random.default_rng(12)
    poses = random_poses(rng, 5, occ, res, origin)
    angles = rng.uniform(-np.pi, np.pi, 70_000)
    ranges = rng.uniform(0.0, 2.9, 70_000)
    kw = dict(sigma_hit=0.01, z_hit=1.0, z_rand=1e-6, range_max=3.0)  # many beams near the top level
    got = lf.eval_sensor_model(poses, angles, ranges, **kw)
    expected = reference_weights(poses, angles, ranges, reference_field(occ, res, 0.5), res, origin, 0.5, **kw)
    assert_within_levels(got, expected, ranges, 0.5, **kw)


def test_a_building_in_a_large_empty_map_is_stored_in_its_box_and_weighs_the_same():
    """Only the box of cells within max_dist of an obstacle is stored (the rest is the ring's
    max_dist): distances everywhere, weights and beam skipping are still the reference's."""
    occ = np.zeros((120, 150), bool)
    occ[70:80, 30:45] = True
    occ[85, 50] = True
    res, max_dist, origin = 0.1, 0.5, (-3.0, 2.0, 0.4)
    grid = rangelib.OccupancyGrid(occ, res, origin)
    lf = rangelib.LikelihoodField(grid, max_dist)
    box_h, box_w = (85 + 5) - (70 - 5) + 1, (50 + 5) - (30 - 5) + 1  # 5 cells = 0.5 m around
    assert lf.memory_bytes == 2 * ((box_h + 2) * (box_w + 2) + 1)
    rows, cols = np.mgrid[0:120, 0:150]
    centres = np.asarray(grid.cell_to_world(np.c_[(cols + 0.5).ravel(), (rows + 0.5).ravel()]))
    field = reference_field(occ, res, max_dist)
    np.testing.assert_allclose(lf.distance(centres), field.ravel(), rtol=1e-15, atol=0)
    rng = np.random.default_rng(13)
    points = np.asarray(grid.cell_to_world(rng.uniform(-10, 160, (5000, 2))))
    np.testing.assert_allclose(lf.distance(points), reference_distance(points, field, res, origin, max_dist),
                               rtol=1e-15, atol=0)
    poses = random_poses(rng, 500, occ, res, origin, margin=10)
    angles, ranges = random_scan(rng, 50, 6.0)
    kw = dict(PARAMS, range_max=6.0)
    expected = reference_weights(poses, angles, ranges, field, res, origin, max_dist, **kw)
    assert_within_levels(lf.eval_sensor_model(poses, angles, ranges, **kw), expected, ranges, max_dist, **kw)
    empty = rangelib.LikelihoodField(rangelib.OccupancyGrid(np.zeros((30, 40), bool), res), max_dist)
    assert empty.memory_bytes == 2 * (2 * 2 + 1)  # the ring alone
    np.testing.assert_array_equal(empty.distance(centres[:100]), max_dist)
