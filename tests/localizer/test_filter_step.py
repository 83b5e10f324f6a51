"""The filter step's one-call and batched paths give what their parts give: ``FilterCore.update``
is weigh, then KLD-sampling's count and the resampling; the motion noise is Box-Muller of the
Philox blocks; the weighing is exp of the log weights; KLD's count is that of the draw itself."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import rangelib
from test_filter_core import cloud, reference_labels

CELL_XY, CELL_THETA = 0.5, np.deg2rad(10.0)
SAMPLERS = ["multinomial", "residual", "stratified", "systematic"]


def plan(sampler: str, threshold: float, low: int, high: int, wanted: int) -> rangelib.ResamplePlan:
    return rangelib.ResamplePlan(sampler, threshold=threshold, cell_xy=CELL_XY, cell_theta=CELL_THETA, epsilon=0.05,
                                 z=2.33, low=low, high=high, keep_modes=16, mode_particles=100, wanted=wanted,
                                 log_floor=100.0)


def loaded(n: int, seed: int = 9) -> rangelib.FilterCore:
    """A core with a three-mode cloud and a fake scan's log-likelihoods in its scratch."""
    core = rangelib.FilterCore(seed)
    core.set_particles(cloud(n))
    p = core.particles
    core.log_likelihoods()[:] = -((p[:, 0] - 1.0) ** 2 + (p[:, 1] - 2.0) ** 2) * 3.0
    return core


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("threads", [1, 2])
def test_update_is_weigh_then_kld_count_then_resample(sampler, threads):
    n = 12_000  # above the size where loops split between threads
    for threshold, low, high in ((1.0, n // 20, 4 * n), (1.0, n, n), (0.0, n // 20, 4 * n)):
        one, parts = loaded(n), loaded(n)
        log_mean, resampled = one.update(plan(sampler, threshold, low, high, n // 2), threads=threads)
        assert log_mean == parts.weigh(threads=threads)
        assert resampled == (parts.ess < threshold * n) == (threshold > 0)
        assert one.ess == parts.ess
        if resampled:
            count = n
            if high > low:
                count = parts.kld_count(sampler, high, cell_xy=CELL_XY, cell_theta=CELL_THETA, epsilon=0.05, z=2.33,
                                        low=low, high=high, threads=threads)
                assert low < count < high  # the three modes fill more bins than `low` wants
            parts.resample(sampler, count, keep_modes=16, mode_particles=100, wanted=n // 2, log_floor=100.0,
                           cell_xy=CELL_XY, cell_theta=CELL_THETA, threads=threads)
        np.testing.assert_array_equal(one.particles, parts.particles)
        np.testing.assert_array_equal(one.weights, parts.weights)
        assert one.streams == parts.streams


def test_resample_by_resamples_whatever_the_ess():
    n = 3000
    one, parts = loaded(n), loaded(n)
    one.weigh(threads=1), parts.weigh(threads=1)
    one.resample_by(plan("systematic", 0.0, n // 2, 4 * n, n // 2), threads=1)
    count = parts.kld_count("systematic", 4 * n, cell_xy=CELL_XY, cell_theta=CELL_THETA, epsilon=0.05, z=2.33,
                            low=n // 2, high=4 * n, threads=1)
    parts.resample("systematic", count, keep_modes=16, mode_particles=100, wanted=n // 2, cell_xy=CELL_XY,
                   cell_theta=CELL_THETA, threads=1)
    np.testing.assert_array_equal(one.particles, parts.particles)
    assert one.streams == parts.streams and one.size >= count  # the kept modes top the draw up


def test_resample_by_a_given_count_is_resample_with_the_plans_modes_and_cells():
    n, count = 3000, 1234
    one, parts = loaded(n), loaded(n)
    one.weigh(threads=1), parts.weigh(threads=1)
    by = plan("stratified", 0.3, n // 2, 4 * n, n // 2)
    assert by.threshold == 0.3
    one.resample_by(by, count=count, threads=1)
    parts.resample("stratified", count, keep_modes=16, mode_particles=100, wanted=n // 2, cell_xy=CELL_XY,
                   cell_theta=CELL_THETA, threads=1)
    np.testing.assert_array_equal(one.particles, parts.particles)
    np.testing.assert_array_equal(one.weights, parts.weights)
    assert one.streams == parts.streams and one.size >= count
    with pytest.raises(ValueError, match="count >= 1"):
        one.resample_by(by, count=0)


def test_a_plan_refuses_what_is_not_one():
    good = dict(threshold=0.5, cell_xy=0.5, cell_theta=0.2, epsilon=0.05, z=2.33, low=10, high=100)
    with pytest.raises(ValueError, match="unknown resampler"):
        rangelib.ResamplePlan("bogus", **good)
    for bad in ({"threshold": 1.5}, {"threshold": np.nan}, {"cell_xy": 0.0}, {"epsilon": 0.0}, {"z": -1.0},
                {"low": 200}):
        with pytest.raises(ValueError):
            rangelib.ResamplePlan("systematic", **{**good, **bad})


def test_motion_noise_is_box_muller_of_the_philox_blocks():
    """Particle i's noise is block i of its stream: radii sqrt(-2 log u) of words 0 and 2 and
    angles 2 pi u of words 1 and 3, u = (w + 1/2) / 2^32 (300 particles: batches and a partial one)."""
    seed, n = 12345, 300
    core = rangelib.FilterCore(seed)
    core.set_particles(np.zeros((n, 3)))
    stream = core.streams
    core.predict_gaussian((0.0, 0.0, 0.0), sigma_x=1.0, sigma_y=1.0, sigma_theta=1.0, k_trans=0.0, k_rot=0.0, threads=1)
    u = (np.array([rangelib.philox4x32(seed, stream, i) for i in range(n)], dtype=float) + 0.5) * 2.0**-32
    r0, r1 = np.sqrt(-2 * np.log(u[:, 0])), np.sqrt(-2 * np.log(u[:, 2]))
    a0, a1 = 2 * np.pi * u[:, 1], 2 * np.pi * u[:, 3]
    np.testing.assert_allclose(core.particles[:, 0], r0 * np.cos(a0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(core.particles[:, 1], r0 * np.sin(a0), rtol=1e-12, atol=1e-12)
    heading = (r1 * np.cos(a1) + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(core.particles[:, 2], heading, rtol=1e-12, atol=1e-12)


def test_odometry_noise_moves_along_the_drawn_heading():
    """Table 5.6 on the same blocks: rot1_hat, trans_hat, rot2_hat = rot1, trans, rot2 plus the
    normals times their stds, then x + trans_hat cos(theta + rot1_hat), y + trans_hat
    sin(theta + rot1_hat), theta + rot1_hat + rot2_hat (wrapped), from poses of every heading."""
    seed, n, (a1, a2, a3, a4) = 77, 300, (0.3, 0.2, 0.4, 0.1)
    rng = np.random.default_rng(3)
    start = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-np.pi, np.pi, n)])
    core = rangelib.FilterCore(seed)
    core.set_particles(start)
    stream = core.streams
    dx, dy, dtheta = 0.3, 0.1, 0.2
    core.predict_odometry((dx, dy, dtheta), alpha1=a1, alpha2=a2, alpha3=a3, alpha4=a4, threads=1)
    u = (np.array([rangelib.philox4x32(seed, stream, i) for i in range(n)], dtype=float) + 0.5) * 2.0**-32
    r0, r1 = np.sqrt(-2 * np.log(u[:, 0])), np.sqrt(-2 * np.log(u[:, 2]))
    z0, z1, z2 = r0 * np.cos(2 * np.pi * u[:, 1]), r0 * np.sin(2 * np.pi * u[:, 1]), r1 * np.cos(2 * np.pi * u[:, 3])
    rot1, trans = np.arctan2(dy, dx), np.hypot(dx, dy)
    rot2 = dtheta - rot1
    rot1_hat = rot1 + z0 * np.sqrt(a1 * rot1**2 + a2 * trans**2)
    trans_hat = trans + z1 * np.sqrt(a3 * trans**2 + a4 * (rot1**2 + rot2**2))
    rot2_hat = rot2 + z2 * np.sqrt(a1 * rot2**2 + a2 * trans**2)
    heading = start[:, 2] + rot1_hat
    got = core.particles
    np.testing.assert_allclose(got[:, 0], start[:, 0] + trans_hat * np.cos(heading), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], start[:, 1] + trans_hat * np.sin(heading), rtol=0, atol=1e-12)
    turn = (got[:, 2] - (heading + rot2_hat) + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(turn, 0.0, rtol=0, atol=1e-12)


log_values = st.one_of(st.floats(-800.0, 0.0), st.floats(-5.0, 0.0), st.just(-np.inf), st.just(np.nan))


@settings(max_examples=60, deadline=None)
@given(st.lists(log_values, min_size=1, max_size=300), st.floats(-1e4, 1e4))
def test_weigh_is_exp_of_the_log_weights(values, offset):
    """The new weights are exp(l - max l) normalised (NaN as zero likelihood); those more than
    708 below the best (under 3e-308 of it) may be 0."""
    core = rangelib.FilterCore(0)
    core.set_particles(np.zeros((len(values), 3)))
    log_l = np.array(values) + offset
    core.log_likelihoods()[:] = log_l
    log_mean = core.weigh(threads=1)
    finite = np.where(np.isnan(log_l), -np.inf, log_l)
    if not np.isfinite(finite.max()):
        assert log_mean is None
        return
    ref = np.exp(finite - finite.max())
    # The log weights (offset by log(1 / N)) are subtracted at the offset's scale: a few of its ulps.
    rtol = 1e-13 + 8 * np.finfo(float).eps * (abs(offset) + 10.0)
    np.testing.assert_allclose(core.weights, ref / ref.sum(), rtol=rtol, atol=1e-300)
    assert log_mean == pytest.approx(finite.max() + np.log(ref.sum()) - np.log(len(values)), rel=1e-13, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32), st.integers(1, 400), st.integers(1, 40), st.sampled_from(SAMPLERS), st.floats(0.5, 8.0))
def test_kld_count_is_the_count_of_the_draw_itself(seed, n, factor, sampler, power):
    """The bins of a draw of `high` are the buckets of the particles it picks: the count the core
    takes from per-particle pick counts is the one of the indices drawn (the same stream)."""
    rng = np.random.default_rng(seed)
    core = rangelib.FilterCore(seed)
    core.set_particles(cloud(n, seed % 1000))
    core.set_weights(rng.random(n) ** power + 1e-300)
    stream, high = core.streams, factor * n
    got = core.kld_count(sampler, high, cell_xy=CELL_XY, cell_theta=CELL_THETA, epsilon=0.05, z=2.33, low=1, high=high,
                         threads=1)
    drawn = rangelib.draw(sampler, core.weights, high, seed=seed, stream=stream)
    bins = rangelib.occupied_buckets(core.particles[np.unique(drawn)], CELL_XY, CELL_THETA)
    assert got == rangelib.kld_particles(bins, 0.05, 2.33, 1, high)


@pytest.mark.parametrize("spread", [0.0, 20.0])
def test_clusters_of_a_compact_cloud_are_those_of_a_spread_one(spread):
    """A tracking cloud's buckets span a small box, indexed directly; a few far particles make the
    box too large and the buckets are hashed: the partition is the connected components either way."""
    rng = np.random.default_rng(3)
    particles = cloud(4000, 5)
    if spread:
        particles = np.vstack([particles, np.c_[rng.uniform(-spread, spread, (40, 2)), rng.uniform(-np.pi, np.pi, 40)]])
    got = rangelib.cluster_labels(particles, CELL_XY, CELL_THETA)
    ref = reference_labels(particles, CELL_XY, CELL_THETA)
    pairs = np.unique(np.c_[got, ref], axis=0)
    assert len(pairs) == len(np.unique(got)) == len(np.unique(ref))
    # Numbered by first appearance, as the hash numbers them.
    firsts = np.unique(got, return_index=True)[1]
    assert np.all(np.diff(firsts) > 0)
    bins = int(np.floor(2 * np.pi / CELL_THETA))
    keys = np.c_[np.floor(particles[:, :2] / CELL_XY), np.floor((particles[:, 2] + np.pi) / (2 * np.pi / bins)) % bins]
    assert rangelib.occupied_buckets(particles, CELL_XY, CELL_THETA) == len(np.unique(keys, axis=0))


def test_non_finite_poses_get_buckets_of_their_own_and_leave_the_rest_alone():
    """A NaN or infinite coordinate (its bucket off any box) sends the cloud to the hash table:
    the finite particles keep the labels the box gave them."""
    particles = cloud(3000, 2)
    alone = rangelib.cluster_labels(particles, CELL_XY, CELL_THETA)
    odd = np.array([[np.nan, 0.0, 0.0], [np.inf, 1.0, 0.0], [0.0, -np.inf, 0.0], [1.0, 2.0, np.nan]])
    got = rangelib.cluster_labels(np.vstack([particles, odd]), CELL_XY, CELL_THETA)
    np.testing.assert_array_equal(got[:3000], alone)  # the same numbering: by first appearance
    assert len(np.unique(got[3000:])) == 4 and not np.isin(got[3000:], alone).any()


@pytest.mark.parametrize("cell_xy", [0.5, 0.3, 0.1, 7.0])
def test_buckets_on_the_cells_edges_are_those_of_the_division(cell_xy):
    """Coordinates on a cell's edge as it rounds and an ulp either side, headings on a bin's edge,
    fall in the bucket of floor(x / cell_xy) and floor((theta + pi) / bin): each shares a bucket
    with the middle of the cell numpy's floor gives it, and with no neighbour's."""
    bins = int(np.floor(2 * np.pi / CELL_THETA))
    width = 2 * np.pi / bins
    edges = np.r_[np.arange(-40, 41) * cell_xy, np.arange(-40, 41) * cell_xy * 3.0]
    values = np.r_[edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf)]
    heading_edges = -np.pi + np.arange(bins) * width
    headings = np.r_[heading_edges, np.nextafter(heading_edges, -np.inf), np.nextafter(heading_edges, np.inf)]
    headings = headings[(headings >= -np.pi) & (headings < np.pi)]
    poses = [(v, 0.25 * cell_xy, 0.01) for v in values] + [(0.25 * cell_xy, v, 0.01) for v in values]
    poses += [(0.25 * cell_xy, 0.25 * cell_xy, h) for h in headings]
    for x, y, theta in poses:
        i, j = np.floor(x / cell_xy), np.floor(y / cell_xy)
        k = np.floor((theta + np.pi) / width) % bins
        middle = ((i + 0.5) * cell_xy, (j + 0.5) * cell_xy, -np.pi + (k + 0.5) * width)
        assert rangelib.occupied_buckets(np.array([(x, y, theta), middle]), cell_xy, CELL_THETA) == 1, (x, y, theta)
        for d in (-1.0, 1.0):
            beside = (middle[0] + d * cell_xy, middle[1], middle[2])
            assert rangelib.occupied_buckets(np.array([(x, y, theta), beside]), cell_xy, CELL_THETA) == 2
