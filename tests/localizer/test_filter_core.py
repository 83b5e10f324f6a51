"""rangelib.FilterCore, the filter's C++ state and step: exact repeats, thread independence,
views, the weighing, and its parts against plain numpy definitions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import rangelib

CELL_XY, CELL_THETA = 0.5, np.deg2rad(10.0)


def cloud(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = np.array([[1.0, 2.0, 3.0], [6.0, -1.0, -1.0], [-4.0, 0.5, 0.2]])
    poses = centres[rng.integers(0, 3, n)] + rng.normal(0.0, [0.4, 0.4, 0.3], (n, 3))
    poses[:, 2] = (poses[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return poses


def run(threads: int, seed: int = 7, n: int = 30_000, steps: int = 4) -> rangelib.FilterCore:
    """A few full steps (both motion models, a fake scan's log-likelihoods, KLD and the kept modes)."""
    core = rangelib.FilterCore(seed)
    core.set_particles(cloud(n))
    for step in range(steps):
        if step % 2:
            core.predict_gaussian((0.1, 0.0, 0.05), sigma_x=0.02, sigma_y=0.01, sigma_theta=0.02, k_trans=0.1, k_rot=0.1,
                                  threads=threads)
        else:
            core.predict_odometry((0.1, 0.02, 0.05), alpha1=0.05, alpha2=0.05, alpha3=0.05, alpha4=0.01, threads=threads)
        p = core.particles
        core.log_likelihoods()[:] = -((p[:, 0] - 1.0) ** 2 + (p[:, 1] - 2.0) ** 2) * 3.0
        assert core.weigh(threads=threads) is not None
        count = core.kld_count("systematic", 4 * n, cell_xy=CELL_XY, cell_theta=CELL_THETA, epsilon=0.05, z=2.33,
                               low=n // 2, high=4 * n, threads=threads)
        core.resample("systematic" if step < 2 else "multinomial", count, keep_modes=16, mode_particles=100, wanted=n // 2,
                      log_floor=100.0, cell_xy=CELL_XY, cell_theta=CELL_THETA, threads=threads)
    return core


def test_one_and_two_threads_give_the_same_bits():
    one, two = run(1), run(2)
    np.testing.assert_array_equal(one.particles, two.particles)
    np.testing.assert_array_equal(one.weights, two.weights)
    assert one.streams == two.streams
    assert [one.estimate(True, threads=1)[0].tolist()] == [two.estimate(True, threads=2)[0].tolist()]


def test_a_seed_repeats_exactly_and_another_differs():
    a, b, c = run(2, seed=3, steps=2), run(2, seed=3, steps=2), run(2, seed=4, steps=2)
    np.testing.assert_array_equal(a.particles, b.particles)
    assert a.size != c.size or not np.array_equal(a.particles, c.particles)


def test_philox_known_answers():
    # Random123's known-answer vectors of Philox4x32-10 (counter words 0..3, key words 0..1).
    assert rangelib.philox4x32(0, 0, 0) == (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)
    ones = 2**64 - 1
    assert rangelib.philox4x32(ones, ones, ones) == (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)
    got = rangelib.philox4x32(0x299F31D0A4093822, 0x0370734413198A2E, 0x85A308D3243F6A88)
    assert got == (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)


def test_views_are_read_only_snapshots():
    core = rangelib.FilterCore(0)
    core.set_particles(cloud(1000))
    before, weights = core.particles, core.weights
    kept = before.copy()
    with pytest.raises(ValueError):
        before[0, 0] = 1.0
    core.predict((1.0, 0.0, 0.0), threads=1)
    core.log_likelihoods()[:] = np.linspace(0, 5, 1000)
    core.weigh(threads=1)
    core.resample("systematic", 1500, threads=1)
    np.testing.assert_array_equal(before, kept)  # the state of its time, though the core moved on
    np.testing.assert_array_equal(weights, np.full(1000, 1e-3))
    assert core.size == 1500 and core.particles.shape == (1500, 3)


def test_weigh_normalises_in_log_space_and_resets_when_nothing_is_finite():
    core = rangelib.FilterCore(0)
    core.set_particles(np.zeros((5, 3)))
    core.set_weights([0.1, 0.2, 0.3, 0.4, 0.0])
    log_l = np.array([-1e4, -1e4 + 1.0, np.nan, -1e4 + 2.0, -1e4 + 3.0])  # far below exp's range but for the max
    core.log_likelihoods()[:] = log_l
    log_mean = core.weigh(threads=1)
    # Reference: prior weights times likelihoods, NaN as zero, the zero prior weight as zero.
    ref = np.array([0.1, 0.2, 0.0, 0.4, 0.0]) * np.exp(np.nan_to_num(log_l, nan=-np.inf) + 1e4)
    np.testing.assert_allclose(core.weights, ref / ref.sum(), rtol=1e-10)  # log then exp of the priors
    assert log_mean == pytest.approx(np.log(ref.sum()) - 1e4, rel=1e-12)
    assert core.ess == pytest.approx(1.0 / np.sum((ref / ref.sum()) ** 2), rel=1e-10)
    core.log_likelihoods()[:] = [np.nan, -np.inf, np.nan, -np.inf, np.inf]  # +inf is no weight either
    assert core.weigh(threads=1) is None
    np.testing.assert_array_equal(core.weights, np.full(5, 0.2))
    assert core.ess == 5


def test_set_weights_normalises_and_sets_the_ess():
    """ESS = 1 / sum(w_i^2) of the normalised weights (Kish), not 1 / sum(w_i) (always 1)."""
    core = rangelib.FilterCore(0)
    core.set_particles(np.zeros((4, 3)))
    core.set_weights([2.0, 1.0, 1.0, 0.0])
    np.testing.assert_allclose(core.weights, [0.5, 0.25, 0.25, 0.0], rtol=1e-15)
    assert core.ess == pytest.approx(1.0 / (0.25 + 0.0625 + 0.0625), rel=1e-12)  # 8 / 3 of 4 particles
    core.set_weights(np.ones(4))
    assert core.ess == pytest.approx(4.0, rel=1e-12)


def test_resampling_is_the_free_draw_of_its_stream():
    core = rangelib.FilterCore(11)
    poses = cloud(2000)
    core.set_particles(poses)
    core.log_likelihoods()[:] = np.random.default_rng(1).normal(0, 2, 2000)
    core.weigh(threads=1)
    weights = np.array(core.weights)
    for sampler in ("multinomial", "systematic", "stratified", "residual"):
        stream = core.streams
        assert not np.array_equal(rangelib.draw(sampler, weights, 3000, seed=11, stream=stream), rangelib.draw(
            sampler, weights, 3000, seed=11, stream=stream + 1)) or sampler == "residual"
        indices = core.draw(sampler, 3000, threads=2)
        np.testing.assert_array_equal(indices, rangelib.draw(sampler, weights, 3000, seed=11, stream=stream))
    stream = core.streams
    core.resample("stratified", 2500, threads=2)
    np.testing.assert_array_equal(core.particles, poses[rangelib.draw("stratified", weights, 2500, seed=11, stream=stream)])
    np.testing.assert_array_equal(core.weights, np.full(2500, 1 / 2500))


def test_kld_count_counts_the_buckets_its_draw_picks():
    core = rangelib.FilterCore(5)
    poses = cloud(5000)
    core.set_particles(poses)
    stream = core.streams
    got = core.kld_count("systematic", 100_000, cell_xy=CELL_XY, cell_theta=CELL_THETA, epsilon=0.05, z=2.33, low=100,
                         high=100_000, threads=2)
    picked = rangelib.draw_counts("systematic", np.full(5000, 1.0), 100_000, seed=5, stream=stream) > 0
    bins = rangelib.occupied_buckets(poses[picked], CELL_XY, CELL_THETA)
    k = bins - 1  # Fox 2003, by hand
    wanted = k / (2 * 0.05) * (1 - 2 / (9 * k) + np.sqrt(2 / (9 * k)) * 2.33) ** 3
    assert got == rangelib.kld_particles(bins, 0.05, 2.33, 100, 100_000) == min(100_000, int(np.ceil(wanted)))
    assert rangelib.kld_particles(1, 0.05, 2.33, 100, 1000) == 100
    assert rangelib.kld_particles(10**6, 0.05, 2.33, 100, 1000) == 1000


def reference_labels(particles: np.ndarray, cell_xy: float, cell_theta: float) -> np.ndarray:
    """Clusters by definition (the numpy implementation the C++ replaced): connected components of
    the occupied buckets under 26-connectivity, the heading bins wrapping."""
    bins = max(1, int(np.floor(2 * np.pi / cell_theta)))
    i, j = np.floor(particles[:, 0] / cell_xy).astype(np.int64), np.floor(particles[:, 1] / cell_xy).astype(np.int64)
    wrapped = (particles[:, 2] + np.pi) % (2 * np.pi) - np.pi
    k = np.floor((wrapped + np.pi) / (2 * np.pi / bins)).astype(np.int64) % bins
    keys, bucket_of = np.unique(np.c_[i, j, k], axis=0, return_inverse=True)
    index = {tuple(key): b for b, key in enumerate(keys.tolist())}
    src, dst = [], []
    for b, (bi, bj, bk) in enumerate(keys.tolist()):
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for dk in (-1, 0, 1):
                    other = index.get((bi + di, bj + dj, (bk + dk) % bins))
                    if other is not None:
                        src.append(b)
                        dst.append(other)
    graph = coo_matrix((np.ones(len(src)), (src, dst)), shape=(len(keys),) * 2)
    return connected_components(graph, directed=False)[1][bucket_of.reshape(-1)]


@pytest.mark.parametrize("cell_theta", [np.deg2rad(10.0), 2.5, 7.0])  # 36 heading bins, 2, 1
def test_cluster_labels_match_connected_components(cell_theta):
    rng = np.random.default_rng(8)
    particles = np.vstack([cloud(3000, 2), np.c_[rng.uniform(-20, 20, (300, 2)), rng.uniform(-np.pi, np.pi, 300)]])
    got = rangelib.cluster_labels(particles, 0.5, cell_theta)
    ref = reference_labels(particles, 0.5, cell_theta)
    # The same partition: a one-to-one map between the two numberings.
    pairs = np.unique(np.c_[got, ref], axis=0)
    assert len(pairs) == len(np.unique(got)) == len(np.unique(ref))
    assert got.min() == 0 and got.max() == len(np.unique(got)) - 1


def test_estimate_of_the_core_is_the_free_estimate():
    core = rangelib.FilterCore(1)
    poses = cloud(4000)
    core.set_particles(poses)
    core.log_likelihoods()[:] = np.random.default_rng(2).normal(0, 1, 4000)
    core.weigh(threads=1)
    for cluster in (False, True):
        got, ref = core.estimate(cluster, threads=2), rangelib.estimate_pose(poses, core.weights, cluster)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
        assert got[2:] == ref[2:]


def test_replace_sets_poses_and_average_weights():
    core = rangelib.FilterCore(1)
    core.set_particles(np.zeros((4, 3)))
    core.set_weights([0.1, 0.2, 0.3, 0.4])
    core.replace(np.array([1, 3]), np.array([[1.0, 2.0, 4.0], [3.0, 4.0, 0.5]]))
    np.testing.assert_allclose(core.particles[1], [1.0, 2.0, 4.0 - 2 * np.pi])
    expected = np.array([0.1, 0.25, 0.3, 0.25])
    np.testing.assert_allclose(core.weights, expected / expected.sum())
    with pytest.raises(IndexError):
        core.replace(np.array([4]), np.zeros((1, 3)))


def test_bad_input_is_refused():
    core = rangelib.FilterCore(0)
    with pytest.raises(ValueError):
        core.set_particles(np.zeros((0, 3)))
    with pytest.raises(ValueError):
        core.set_particles(np.zeros((3, 2)))
    core.set_particles(np.zeros((3, 3)))
    for weights in ([1.0, 2.0], [1.0, -1.0, 1.0], [0.0, 0.0, 0.0], [np.nan, 1.0, 1.0]):
        with pytest.raises(ValueError):
            core.set_weights(weights)
    with pytest.raises(ValueError, match="unknown resampler"):
        core.resample("bogus", 3)
    with pytest.raises(ValueError):
        core.resample("systematic", 3, cell_xy=0.0)
    with pytest.raises(ValueError):
        core.predict((0.0, 0.0, 0.0), threads=-1)


def test_a_warm_step_allocates_no_particle_buffers():
    """Once warm, the particles and the weights each alternate between two buffers (predict and
    resample, weigh and resample: each step ends in the buffer it began in); a view held past a
    step would make the core take a fresh one instead."""
    core = rangelib.FilterCore(2)
    core.set_particles(cloud(20_000))
    seen: set[int] = set()
    for step in range(12):
        core.predict_odometry((0.1, 0.0, 0.05), alpha1=0.05, alpha2=0.05, alpha3=0.05, alpha4=0.01, threads=2)
        core.log_likelihoods()[:] = -np.abs(core.particles[:, 0])
        core.weigh(threads=2)
        core.resample("systematic", 20_000, keep_modes=16, wanted=20_000, threads=2)
        if step >= 2:
            seen |= {core.particles.__array_interface__["data"][0], core.weights.__array_interface__["data"][0]}
    assert len(seen) == 2
