"""The likelihood field kernel weighs poses in blocks, in vector lanes where the build has them,
over chunks of blocks on the thread pool. None of that may change a bit: a pose's weight is the
same alone, in any batch, on any thread count, on the vector path and on the scalar one, and an
endpoint however far off the map reads max_dist."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import rangelib
from grids import walled_blocks
from lf_levels import assert_within_levels, log_p

PARAMS = dict(sigma_hit=0.2, z_hit=0.9, z_rand=0.1, range_max=5.0)
RES, MAX_DIST = 0.1, 0.5


def scan(rng, k):
    return np.sort(rng.uniform(-np.pi, np.pi, k)), rng.uniform(0.0, 4.0, k)


@pytest.fixture(scope="module")
def room():
    occ = walled_blocks((70, 90), 1, blocks=15, largest=6)
    return occ, rangelib.OccupancyGrid(occ, RES, (-2.0, 1.0, 0.2))


def poses_in(grid, rng, n):
    """Poses over the grid's rectangle and 1 m beyond it, every 7th not finite."""
    h, w = grid.shape
    uv = np.c_[rng.uniform(-10, w + 10, n), rng.uniform(-10, h + 10, n)]
    poses = np.c_[grid.cell_to_world(uv), rng.uniform(-np.pi, np.pi, n)]
    poses[3::7, rng.integers(0, 3)] = np.nan
    return poses


@pytest.mark.parametrize("n", [1, 15, 16, 17, 63, 64, 65, 129, 1001])
def test_a_pose_weighs_the_same_alone_in_any_batch_and_on_any_thread_count(room, n):
    """N smaller than a block, not a multiple of the lanes or of a block, and over many blocks."""
    occ, grid = room
    lf = rangelib.LikelihoodField(grid, MAX_DIST)
    rng = np.random.default_rng(n)
    poses = poses_in(grid, rng, n)
    angles, ranges = scan(rng, 37)
    alone = np.array([lf.eval_sensor_model(p[None], angles, ranges, **PARAMS, threads=1)[0] for p in poses])
    assert np.isnan(alone[3::7]).all() and np.isfinite(np.delete(alone, np.s_[3::7])).all()
    for threads in (1, 2, 3):
        np.testing.assert_array_equal(lf.eval_sensor_model(poses, angles, ranges, **PARAMS, threads=threads), alone)
    # Beam skipping's counting pass goes over the same blocks and lanes.
    skip = (0.3, 0.2, 1.0)
    skipped = [np.zeros(37, bool) for _ in range(3)]
    runs = [lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=skip, skipped=s, threads=t)
            for t, s in zip((1, 2, 3), skipped)]
    for r, s in zip(runs[1:], skipped[1:]):
        np.testing.assert_array_equal(r, runs[0])
        np.testing.assert_array_equal(s, skipped[0])


def test_endpoints_past_any_integer_width_read_max_dist():
    """Endpoints 2^31 or 2^32 cells (and more) off the map, either side, or one such coordinate
    and the other on the map: all read max_dist, whatever width the lanes convert to. A column
    of 2^32 + c cut to 32 bits would read the map's cell c, here next to a wall."""
    occ = np.zeros((8, 12), bool)
    occ[:, :2] = True
    grid = rangelib.OccupancyGrid(occ, 1.0)
    lf = rangelib.LikelihoodField(grid, 3.0)
    kw = dict(sigma_hit=1.0, z_hit=0.9, z_rand=0.1, range_max=10.0)
    on_map = 3.5
    far = [2.0**31 + on_map, 2.0**32 + on_map, -(2.0**31) + on_map, -(2.0**32) + on_map, 2.0**63, -(2.0**64),
           1e300, -1e300]
    poses = [[x, on_map, 0.0] for x in far] + [[on_map, y, 0.0] for y in far] + [[x, x, 0.0] for x in far]
    angles, ranges = np.zeros(5), np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    expected = 5 * log_p(3.0, **kw)
    for threads in (1, 2):
        got = lf.eval_sensor_model(np.array(poses), angles, ranges, **kw, threads=threads)
        np.testing.assert_allclose(got, expected, rtol=1e-12)
    near = lf.eval_sensor_model(np.array([[on_map, on_map, 0.0]]), angles, ranges, **kw)[0]
    assert near > expected + 1.0  # the cells by the wall are not at max_dist


def test_the_scalar_path_and_the_vector_path_give_the_same_bits():
    """A grid over 32765 cells wide takes the scalar path (the vector paths form indices from
    16-bit rows and columns), a narrow one the build's widest. One obstacle far to the right
    widens the stored box past that without changing a cell near the left end, where the poses
    and their endpoints are: the weights (and beam skipping's choices) must be equal to the bit,
    and within the quantization of the model's at the distances `distance` reports."""
    h, w = 24, 33_000
    narrow = np.zeros((h, w), bool)
    narrow[:, :120] = walled_blocks((h, 120), 2, blocks=15, largest=6)
    wide = narrow.copy()
    wide[h // 2, w - 5] = True
    rng = np.random.default_rng(7)
    uv = np.c_[rng.uniform(-5, 90, 700), rng.uniform(-5, h + 5, 700)]
    poses = np.c_[uv * RES, rng.uniform(-np.pi, np.pi, 700)]
    angles, ranges = scan(rng, 45)
    ranges = np.minimum(ranges, 2.0)  # endpoints stay left of column 120 + 20
    # A skipping threshold between two beams' shares of endpoints within 0.2 m of an obstacle.
    heading = poses[:, 2:3] + angles
    ends = np.stack([poses[:, :1] + ranges * np.cos(heading), poses[:, 1:2] + ranges * np.sin(heading)], axis=-1)
    near = rangelib.LikelihoodField(rangelib.OccupancyGrid(narrow, RES), MAX_DIST).distance(ends.reshape(-1, 2))
    levels = np.unique((near.reshape(ends.shape[:2]) < 0.2).mean(axis=0))
    skip = (0.2, (levels[len(levels) // 2 - 1] + levels[len(levels) // 2]) / 2, 1.0)
    results = []
    for occ in (narrow, wide):
        lf = rangelib.LikelihoodField(rangelib.OccupancyGrid(occ, RES), MAX_DIST)
        skipped = np.zeros(45, bool)
        results.append((lf.eval_sensor_model(poses, angles, ranges, **PARAMS),
                        lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=skip, skipped=skipped),
                        skipped))
    for a, b in zip(*results):
        np.testing.assert_array_equal(a, b)
    assert 0 < results[0][2].sum() < 45  # the skipping pass decided something
    # Each weight is the model's log p summed over the distances `distance` reports at the endpoints.
    expected = log_p(near.reshape(ends.shape[:2]), **PARAMS).sum(axis=1)
    assert_within_levels(results[0][0], expected, ranges, MAX_DIST, **PARAMS)


def test_a_spread_cloud_weighed_tile_by_tile_gives_each_pose_its_own_weight():
    """Poses spread over more cells than a small core's L2 holds levels for are weighed in tiles,
    not in the given order: each pose must still get its own weight (as alone, on any thread
    count, poses far off the map and not finite included), and beam skipping's counts must be
    those of the poses, whatever the order they were counted in."""
    occ = walled_blocks((640, 720), 3, blocks=15, largest=6)
    res, max_dist = 0.05, 0.5
    grid = rangelib.OccupancyGrid(occ, res, (3.0, -1.0, 0.1))
    lf = rangelib.LikelihoodField(grid, max_dist)
    rng = np.random.default_rng(9)
    poses = poses_in(grid, rng, 2001)
    poses[5] = [1e12, -1e12, 0.0]
    poses[6] = [-1e12, 3.0, 1.0]
    angles, ranges = scan(rng, 23)
    alone = np.array([lf.eval_sensor_model(p[None], angles, ranges, **PARAMS, threads=1)[0] for p in poses])
    for threads in (1, 2, 3):
        np.testing.assert_array_equal(lf.eval_sensor_model(poses, angles, ranges, **PARAMS, threads=threads), alone)
    # Beam skipping: a beam is kept when more than `threshold` of the poses have its endpoint
    # within `near` of an obstacle, by the distances `distance` reports for those endpoints.
    near = 0.3
    heading = poses[:, 2:3] + angles
    ends = np.stack([poses[:, :1] + ranges * np.cos(heading), poses[:, 1:2] + ranges * np.sin(heading)], axis=-1)
    finite = np.isfinite(ends).all(axis=-1)
    d = np.full(ends.shape[:2], np.inf)
    d[finite] = lf.distance(ends[finite])
    share = (d < near).sum(axis=0) / len(poses)
    levels = np.unique(share)
    threshold = (levels[len(levels) // 2 - 1] + levels[len(levels) // 2]) / 2  # between two shares
    expected = share <= threshold
    assert 0 < expected.sum() < len(angles)
    for threads in (1, 2, 3):
        skipped = np.zeros(len(angles), bool)
        w = lf.eval_sensor_model(poses, angles, ranges, **PARAMS, beam_skip=(near, threshold, 1.0), skipped=skipped,
                                 threads=threads)
        np.testing.assert_array_equal(skipped, expected)
        kept = [lf.eval_sensor_model(p[None], angles[~expected], ranges[~expected], **PARAMS)[0] for p in poses[:50]]
        np.testing.assert_array_equal(w[:50], kept)


@pytest.fixture(scope="module")
def big_room():
    """A grid of 600 x 700 cells, more than the 512 x 512 a cloud must span to be sorted."""
    return rangelib.OccupancyGrid(walled_blocks((600, 700), 4, blocks=15, largest=6), 0.05, (1.0, 2.0, -0.3))


def over_the_grid(grid, rng, n):
    """n poses over the whole grid, corners first (so that even 2 span it)."""
    uv = np.r_[[[0.5, 0.5], [699.5, 599.5], [699.5, 0.5]], np.c_[rng.uniform(0, 700, n), rng.uniform(0, 600, n)]][:n]
    return np.c_[grid.cell_to_world(uv), rng.uniform(-np.pi, np.pi, n)]


@pytest.mark.parametrize("n", [2, 3, 5, 63, 64, 65, 255, 256, 257, 511, 512, 513, 1025])
def test_the_tile_order_weighs_every_pose_once_on_any_thread_count(big_room, n):
    """Each thread weighs a share of the blocks of the tile order first: for cloud sizes around
    the blocks' and the sample's boundaries, and fewer poses than threads, every pose
    must be written once with its own weight (a pose never written would keep the sentinel, one
    written twice would push another out), the same bits on 1 to 4 threads, and within the
    quantization bound of the model at the distances `distance` reports."""
    grid = big_room
    lf = rangelib.LikelihoodField(grid, MAX_DIST)
    rng = np.random.default_rng(100 + n)
    poses = over_the_grid(grid, rng, n)
    angles, ranges = scan(rng, 19)
    alone = np.array([lf.eval_sensor_model(p[None], angles, ranges, **PARAMS, threads=1)[0] for p in poses])
    for threads in (1, 2, 3, 4):
        out = np.full(n, 7.0)  # not a log-likelihood: a pose left out would show
        lf.eval_sensor_model(poses, angles, ranges, **PARAMS, threads=threads, out=out)
        np.testing.assert_array_equal(out, alone)
    heading = poses[:, 2:3] + angles
    ends = np.stack([poses[:, :1] + ranges * np.cos(heading), poses[:, 1:2] + ranges * np.sin(heading)], axis=-1)
    expected = log_p(lf.distance(ends.reshape(-1, 2)).reshape(n, -1), **PARAMS).sum(axis=1)
    assert_within_levels(alone, expected, ranges, MAX_DIST, **PARAMS)


def test_concurrent_callers_of_the_tiled_kernel_each_get_their_own_weights(big_room):
    """Python threads weigh spread clouds at once (the GIL is released): one caller uses the
    pool, the others threads of their own, each thread starting on its own share of the blocks;
    every weight is the pose's own."""
    lf = rangelib.LikelihoodField(big_room, MAX_DIST)
    rng = np.random.default_rng(11)
    poses = over_the_grid(big_room, rng, 3000)
    angles, ranges = scan(rng, 19)
    want = lf.eval_sensor_model(poses, angles, ranges, **PARAMS, threads=1)
    jobs = [(poses[i % 3 :: 3], 2 + i % 3) for i in range(9)]
    with ThreadPoolExecutor(3) as pool:
        got = list(pool.map(lambda job: lf.eval_sensor_model(job[0], angles, ranges, **PARAMS, threads=job[1]), jobs))
    for i, g in enumerate(got):
        np.testing.assert_array_equal(g, want[i % 3 :: 3])
