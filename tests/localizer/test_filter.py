"""FilterConfig and ParticleFilter: configuration, initialization, weights, and tracking."""

from __future__ import annotations

import numpy as np
import pytest
import rangelib
from scipy.spatial import cKDTree

from localizer.errors import LocalizerError
from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter
from localizer.core.grid_map import Map
from localizer.core.resampling import kld_count
from localizer.io.maps import load_map
from localizer.core.se2 import compose
from shared_data import DATA


@pytest.fixture(scope="module")
def rooms() -> Map:
    occupied = np.zeros((80, 120), bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    occupied[:50, 60] = True  # a wall with a gap
    occupied[30:40, 20:30] = True
    unknown = np.zeros_like(occupied)
    unknown[60:, 90:] = True
    return Map.from_occupancy(occupied, 0.05, (1.0, -2.0, 0.5), unknown=unknown)


def config(**values) -> FilterConfig:
    """A configuration from keys of the flat layout (still read), e.g. ``sigma_hit=3``."""
    return FilterConfig.from_dict(values)


def make_filter(map: Map, range_max: float = 81.83, **values) -> ParticleFilter:
    """A filter on ``map`` for a laser reaching ``range_max`` metres, configured by flat keys."""
    return ParticleFilter(map, config(**values), range_max=range_max)


CENTRE = np.zeros(3)  # the laser's mount: at the robot centre unless a test says otherwise


def test_methods_map_to_rangelib(rooms):
    assert isinstance(make_filter(rooms, method="bl", particles=10).sensor_model.caster, rangelib.Bresenham)
    assert isinstance(make_filter(rooms, method="rm", particles=10).sensor_model.caster, rangelib.RayMarching)
    assert isinstance(make_filter(rooms, method="cddt", particles=10).sensor_model.caster, rangelib.CDDT)
    pruned = make_filter(rooms, method="pcddt", particles=10).sensor_model.caster
    assert isinstance(pruned, rangelib.CDDT) and pruned.pruned
    assert isinstance(make_filter(rooms, method="glt", particles=10).sensor_model.caster, rangelib.GiantLUT)


def test_a_lookup_table_over_budget_is_a_clear_error():
    from localizer.core.casters import make_caster

    grid = rangelib.OccupancyGrid(np.zeros((20000, 20000), bool), 0.05)  # 80 GB of table at 108 bins
    with pytest.raises(LocalizerError, match="glt ray caster.*cddt"):
        make_caster(grid, "glt", 10.0)


def test_initialize_global_covers_free_space(rooms):
    pf = make_filter(rooms, particles=20000, initial_particles_factor=1.0)
    pf.initialize_global()
    assert pf.particles.shape == (20000, 3)
    assert rooms.is_free(pf.particles[:, :2]).all()
    rows, cols, _ = rooms.cell_index(pf.particles[:, :2])
    assert len(np.unique(rows * rooms.shape[1] + cols)) > 0.6 * rooms.free.sum()  # spread over most cells
    assert abs(np.mean(np.cos(pf.particles[:, 2]))) < 0.03 and abs(np.mean(np.sin(pf.particles[:, 2]))) < 0.03
    np.testing.assert_allclose(pf.weights, 1 / 20000)


def test_initialize_pose_statistics(rooms):
    pf = make_filter(rooms, particles=50000, seed=1)
    pf.initialize_pose([2.0, 1.0, 3.0])
    np.testing.assert_allclose(pf.particles[:, :2].mean(axis=0), [2.0, 1.0], atol=0.01)
    np.testing.assert_allclose(pf.particles[:, :2].std(axis=0), [0.5, 0.5], rtol=0.02)
    heading_error = (pf.particles[:, 2] - 3.0 + np.pi) % (2 * np.pi) - np.pi
    assert heading_error.std() == pytest.approx(0.4, rel=0.02)
    assert np.all(np.abs(pf.particles[:, 2]) <= np.pi)
    pf.initialize_pose([0.0, 0.0, 0.0], np.diag([0.01, 0.04, 0.0]))
    np.testing.assert_allclose(pf.particles.std(axis=0), [0.1, 0.2, 0.0], rtol=0.02, atol=1e-12)


def test_same_seed_same_run(rooms):
    angles = np.linspace(-1.5, 1.5, 20)
    scan = np.full(20, 2.0)
    runs = []
    for _ in range(2):
        pf = make_filter(rooms, particles=500, seed=9, resample_threshold=1.0)
        pf.initialize_pose([3.0, 1.0, 0.5])
        pf.predict([0.1, 0.0, 0.05])
        pf.update(scan, angles, laser_pose=CENTRE)
        runs.append(pf.particles.copy())
    np.testing.assert_array_equal(*runs)


def test_update_normalizes_and_resamples(rooms):
    pf = make_filter(rooms, particles=2000, resample_threshold=0.0)
    pf.initialize_pose([3.0, 1.0, 0.5])
    angles = np.linspace(-1.5, 1.5, 30)
    scan = pf.sensor_model.caster.calc_range_repeat_angles(np.array([[3.0, 1.0, 0.5]]), angles)[0]
    pf.update(scan, angles, laser_pose=CENTRE)
    assert pf.weights.sum() == pytest.approx(1.0) and np.all(pf.weights >= 0)
    assert pf.resamples == 0  # threshold 0: never resample
    # The ESS of the weights the update left (no resampling since), 1 / sum(w^2) by definition ...
    assert pf.ess == pytest.approx(1.0 / np.sum(pf.weights**2), rel=1e-9)
    # ... and clearly below N (what an update that changed no weight leaves): the scan, cast from
    # the cloud's centre, tells its particles apart even through the beam model's squash.
    assert pf.ess < 0.9 * 2000
    carried = pf.weights.copy()
    pf.update(scan, angles, laser_pose=CENTRE)  # weights carry over: the second update sharpens them
    assert effective(pf.weights) < effective(carried)
    always = make_filter(rooms, particles=2000, initial_particles_factor=1.0, resample_threshold=1.0, keep_modes=0)
    always.initialize_pose([3.0, 1.0, 0.5])
    always.update(scan, angles, laser_pose=CENTRE)
    assert always.resamples == 1 and np.all(always.weights == 1 / 2000)


def effective(weights):
    return 1.0 / np.sum(weights**2)


def test_tiny_likelihoods_do_not_underflow(rooms):
    pf = make_filter(rooms, particles=1000, beams=0, squash=1.0, resample_threshold=0.0)
    pf.initialize_pose([3.0, 1.0, 0.5])
    angles = np.linspace(-np.pi, np.pi, 2000, endpoint=False)
    far = np.full(2000, 0.0)  # every beam says "touching a wall": log-likelihoods of thousands below 0
    pf.update(far, angles, laser_pose=CENTRE)
    assert pf.weight_resets == 0
    assert np.all(np.isfinite(pf.weights)) and pf.weights.sum() == pytest.approx(1.0) and pf.weights.max() < 1


def test_all_nan_weights_reset_to_uniform(rooms):
    pf = make_filter(rooms, particles=100, resample_threshold=0.0)
    pf.initialize_pose([3.0, 1.0, 0.5])
    pf.particles = np.full((100, 3), np.nan)
    pf.update(np.full(10, 1.0), np.linspace(-1, 1, 10), laser_pose=CENTRE)
    assert pf.weight_resets == 1
    np.testing.assert_array_equal(pf.weights, np.full(100, 1 / 100))
    pf.particles = np.r_[np.tile([3.0, 1.0, 0.5], (50, 1)), np.full((50, 3), np.nan)]  # some finite again: no reset
    pf.update(np.full(10, 1.0), np.linspace(-1, 1, 10), laser_pose=CENTRE)
    assert pf.weight_resets == 1 and pf.weights[50:].sum() == 0


def test_deterministic_predict(rooms):
    pf = make_filter(rooms, particles=10, deterministic=True)
    pf.initialize_pose([3.0, 1.0, 0.5])
    before = pf.particles.copy()
    pf.predict([0.2, 0.1, 0.3])
    np.testing.assert_allclose(pf.particles[:, :2], compose(before, np.array([0.2, 0.1, 0.3]))[:, :2], atol=1e-15)


def test_global_localization_in_rooms(rooms):
    """From particles uniform over free space, a few scans while moving find the robot."""
    pf = make_filter(rooms, 8.0, particles=5000, beams=30, threads=1)
    pf.initialize_global()
    truth_caster = rangelib.Bresenham(rooms.grid, 8.0)
    angles = np.linspace(-np.pi, np.pi, 120, endpoint=False)
    rng = np.random.default_rng(5)
    pose = np.array([3.0, 1.0, 0.5])
    for _ in range(30):
        delta = np.array([0.05, 0.0, 0.05])
        pose = compose(pose, delta)
        pf.predict(delta)
        pf.update(truth_caster.calc_range_repeat_angles(pose[None], angles)[0] + rng.normal(0.0, 0.01, 120), angles,
                  laser_pose=CENTRE)
    estimate = pf.estimate()
    assert np.hypot(*(estimate.pose[:2] - pose[:2])) < 0.25
    assert abs((estimate.pose[2] - pose[2] + np.pi) % (2 * np.pi) - np.pi) < 0.1
    assert estimate.weight > 0.9


@pytest.mark.parametrize("motion", ["odometry", "gaussian"])
def test_a_run_repeats_bit_for_bit_on_any_thread_count(rooms, motion):
    """The whole filter (kernel, noise, KLD, kept modes, estimate) gives the same bits on 1 and 2
    threads, and again for the same seed; another seed gives another run."""
    truth = rangelib.Bresenham(rooms.grid, 8.0)
    angles = np.linspace(-np.pi, np.pi, 90, endpoint=False)

    def run(threads: int, seed: int = 3) -> ParticleFilter:
        pf = make_filter(rooms, 8.0, particles=5000, initial_particles_factor=4.0, beams=30, threads=threads, seed=seed, resample_threshold=1.0,
                         motion_model=motion)  # a 20,000-particle start: loops split between threads
        pf.initialize_global()
        pose = np.array([3.0, 1.0, 0.5])
        for _ in range(4):
            pose = compose(pose, [0.05, 0.0, 0.05])
            pf.predict([0.05, 0.0, 0.05])
            pf.update(truth.calc_range_repeat_angles(pose[None], angles)[0], angles, laser_pose=CENTRE)
        return pf

    one, two, again = run(1), run(2), run(1)
    for other in (two, again):
        np.testing.assert_array_equal(one.particles, other.particles)
        np.testing.assert_array_equal(one.weights, other.weights)
        np.testing.assert_array_equal(one.estimate().pose, other.estimate().pose)
    assert one.resamples == 4
    other = run(1, seed=4)
    assert one.n != other.n or not np.array_equal(one.particles, other.particles)


def straight_and_turn(step: float = 0.1, radius: float = 1.5) -> np.ndarray:
    """Robot-frame increments: 11.5 m straight, a quarter turn to the right, 4 m straight."""
    a = step / radius
    arc = [radius * np.sin(a), -radius * (1 - np.cos(a)), -a]
    return np.vstack([np.tile([step, 0.0, 0.0], (115, 1)), np.tile(arc, (int(round(np.pi / 2 / a)), 1)), np.tile([step, 0.0, 0.0], (40, 1))])


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow)])
def test_tracking_in_the_stata_basement(seed):
    """West along the basement's south corridor (heading pi: the +-pi seam), then north."""
    stata = load_map(DATA / "mit-stata" / "basement_fixed.map.yaml")
    rng = np.random.default_rng(seed)
    increments = straight_and_turn()
    truth = [np.array([-20.0, -0.6, np.pi])]
    for delta in increments:
        truth.append(compose(truth[-1], delta))
    truth = np.array(truth)
    assert stata.is_free(truth[:, :2]).all()
    # Odometry: 5% noise on every increment plus a small constant-size noise.
    odometry = increments + rng.standard_normal(increments.shape) * (0.05 * np.abs(increments) + 0.005)

    angles = np.linspace(-3 * np.pi / 4, 3 * np.pi / 4, 181)
    offset = np.array([0.2, 0.0, 0.0])
    truth_caster = rangelib.Bresenham(stata.grid, 15.0)
    pf = make_filter(stata, 15.0, particles=1000, metres_per_cell=0.1, sigma_hit=0.3, threads=1, seed=seed)
    pf.initialize_pose(truth[0] + [0.1, -0.1, 0.05], np.diag([0.15**2, 0.15**2, 0.1**2]))
    errors = []
    for pose, delta in zip(truth[1:], odometry):
        pf.predict(delta)
        scan = truth_caster.calc_range_repeat_angles(compose(pose, offset)[None], angles)[0]
        pf.update(np.clip(scan + rng.normal(0.0, 0.02, scan.shape), 0.0, 15.0), angles, laser_pose=offset)
        estimate = pf.estimate()
        errors.append(np.hypot(*(estimate.pose[:2] - pose[:2])))
        heading_error = abs((estimate.pose[2] - pose[2] + np.pi) % (2 * np.pi) - np.pi)
        assert heading_error < 0.1
    errors = np.array(errors)
    assert errors.max() < 0.2, errors.max()
    assert np.median(errors) < 0.05
    assert pf.weight_resets == 0
    # Dead reckoning alone drifts further than the filter ever is from the truth.
    dead = [truth[0]]
    for delta in odometry:
        dead.append(compose(dead[-1], delta))
    assert np.hypot(*(dead[-1][:2] - truth[-1, :2])) > errors.max()


def test_global_initialization_keeps_clear_of_walls(rooms):
    pf = make_filter(rooms, particles=2000, initial_particles_factor=5.0, init_clearance=0.3)
    pf.initialize_global()
    assert pf.n == 10000  # the large initial cloud
    rows, cols, _ = rooms.cell_index(pf.particles[:, :2])
    walls = cKDTree(np.argwhere(~rooms.free))  # occupied and unknown cells
    clearance = walls.query(np.column_stack([rows, cols]))[0] * rooms.resolution
    assert clearance.min() >= 0.3 - 1e-9
    everywhere = make_filter(rooms, particles=10000, initial_particles_factor=1.0, init_clearance=0.0)
    everywhere.initialize_global()
    rows, cols, _ = rooms.cell_index(everywhere.particles[:, :2])
    assert (walls.query(np.column_stack([rows, cols]))[0] * rooms.resolution < 0.3).mean() > 0.05


def recovering_filter(rooms, **changes):
    values = dict(particles=2000, initial_particles_factor=1.0, resample_threshold=1.0,
                  recovery_alpha_slow=0.05, recovery_alpha_fast=0.5, keep_modes=0, sigma_hit=0.6,
                  metres_per_cell=0.2, table_width=410, squash=0.1)
    return make_filter(rooms, **(values | changes))


def kidnap_scans(pf):
    """A scan from the filter's pose and one from elsewhere in ``rooms``, 30 beams."""
    angles = np.linspace(-1.5, 1.5, 30)
    here = pf.sensor_model.caster.calc_range_repeat_angles(np.array([[3.0, 1.0, 0.5]]), angles)[0]
    elsewhere = pf.sensor_model.caster.calc_range_repeat_angles(np.array([[5.0, 0.5, 2.5]]), angles)[0]
    return angles, here, elsewhere


def test_augmented_mcl_injects_only_when_the_likelihood_drops(rooms):
    pf = recovering_filter(rooms)
    pf.initialize_pose([3.0, 1.0, 0.5], np.diag([0.01, 0.01, 0.001]))
    angles, scan, elsewhere = kidnap_scans(pf)
    for _ in range(10):  # steady: the scan keeps fitting
        pf.update(scan, angles, laser_pose=CENTRE)
    assert pf.injected == 0 and pf.injection_probability < 0.05
    pf.update(elsewhere, angles, laser_pose=CENTRE)  # kidnapped: the likelihood collapses
    pf.update(elsewhere, angles, laser_pose=CENTRE)
    assert pf.injected > 0.3 * pf.n
    # The injected ones (the others stay by the old pose) go where a global initialization puts
    # particles: free cells clear of walls.
    injected = pf.particles[np.hypot(*(pf.particles[:, :2] - [3.0, 1.0]).T) > 0.5]
    rows, cols, inside = rooms.cell_index(injected[:, :2])
    assert len(injected) > 0.3 * pf.n
    assert inside.all() and np.isin(rows * rooms.shape[1] + cols, pf.spawn_region.cells).all()
    off = ParticleFilter(rooms, pf.config.updated({"recovery.alpha_slow": 0.0, "recovery.alpha_fast": 0.0}), range_max=81.83)
    off.initialize_pose([3.0, 1.0, 0.5], np.diag([0.01, 0.01, 0.001]))
    for ranges in [scan] * 10 + [elsewhere] * 2:
        off.update(ranges, angles, laser_pose=CENTRE)
    assert off.injected == 0 and off.injection_probability == 0.0


def test_augmented_mcl_averages_the_per_beam_likelihood(rooms):
    pf = recovering_filter(rooms, beams=0, squash=1.0, resample_threshold=0.0)  # keep the averages
    pose = np.array([3.0, 1.0, 0.5])
    pf.initialize_pose(pose, np.diag([1e-4, 1e-4, 1e-4]))
    angles = np.linspace(-np.pi, np.pi, 2000, endpoint=False)
    ranges = pf.sensor_model.caster.calc_range_repeat_angles(pose[None], angles)[0]
    pf.update(ranges, angles, laser_pose=CENTRE)
    fit = pf.recovery.w_slow
    # One reading's likelihood, at most the table's largest entry: not e^-thousands.
    assert 0.01 < fit <= pf.sensor_model.table.max()
    ranges[1000:] = np.nan  # half the beams read nothing: the same per-beam fit
    pf.update(ranges, angles, laser_pose=CENTRE)
    assert pf.recovery.w_fast == pytest.approx(fit, rel=0.05)
    pf.update(np.full(2000, 0.0), angles, laser_pose=CENTRE)  # every beam says "touching a wall"
    assert 0 < pf.recovery.w_fast < pf.recovery.w_slow
    assert pf.injection_probability == pytest.approx(1 - pf.recovery.w_fast / pf.recovery.w_slow)
    assert pf.injection_probability > 0.1


def test_a_lost_filter_searches_with_kld_samplings_largest_cloud(rooms):
    pf = recovering_filter(rooms, particles=500, initial_particles_factor=10.0)
    pf.initialize_pose([3.0, 1.0, 0.5], np.diag([1e-4, 1e-4, 1e-4]))
    angles, scan, elsewhere = kidnap_scans(pf)
    for _ in range(10):
        pf.update(scan, angles, laser_pose=CENTRE)
    assert pf.n == 500  # converged: KLD-sampling's fewest
    pf.update(elsewhere, angles, laser_pose=CENTRE)
    pf.update(elsewhere, angles, laser_pose=CENTRE)
    # The injected share spreads over the map, so KLD-sampling counts many bins and draws more.
    assert pf.n > 2000


def test_kld_sampling_shrinks_a_converged_cloud(rooms):
    pf = make_filter(rooms, particles=1000, initial_particles_factor=20.0)
    pf.initialize_global()
    assert pf.n == 20000 and kld(pf, pf.particles) == 20000  # spread over the map: the cap
    pf.resample()
    assert pf.n == 20000
    pf.initialize_pose([3.0, 1.0, 0.5], np.diag([1e-4, 1e-4, 1e-4]))  # one bin or a few
    pf.resample()
    assert pf.n == 1000 and pf.weights.shape == (1000,)
    assert kld(pf, pf.random_poses(200)) > kld(pf, pf.particles[:200])


def kld(pf: ParticleFilter, particles: np.ndarray) -> int:
    """KLD-sampling's count for ``particles`` under ``pf``'s configuration."""
    cfg = pf.config
    xy, theta = cfg.estimate.cells
    res = cfg.resampling
    return kld_count(particles, (xy, theta), res.kld_epsilon, res.kld_z, cfg.particles, cfg.max_particles)


def two_modes(rooms, light_log_weight: float, **changes) -> ParticleFilter:
    """950 particles around one pose and 50 around another 2 m away, the 50 carrying
    ``exp(light_log_weight)`` of the heavy mode's total weight."""
    pf = make_filter(rooms, particles=1000, initial_particles_factor=1.0, **changes)
    rng = np.random.default_rng(5)
    heavy = np.array([2.0, 0.5, 0.3]) + rng.normal(0.0, [0.05, 0.05, 0.02], (950, 3))
    light = np.array([4.0, 0.5, 0.3]) + rng.normal(0.0, [0.05, 0.05, 0.02], (50, 3))
    pf.particles = np.vstack([heavy, light])
    weights = np.concatenate([np.full(950, 1 / 950), np.full(50, np.exp(light_log_weight) / 50)])
    pf.weights = weights / weights.sum()
    return pf


def light_mode(pf: ParticleFilter) -> np.ndarray:
    return pf.particles[:, 0] > 3.0


@pytest.mark.parametrize("log_weight", [-5.0, -20.0, -90.0])
def test_resampling_keeps_a_light_mode_with_its_weight(rooms, log_weight):
    pf = two_modes(rooms, log_weight)
    pf.resample()
    light = light_mode(pf)
    cfg = pf.config
    assert light.sum() >= min(cfg.resampling.mode_particles, cfg.particles // cfg.resampling.keep_modes) > 0  # topped up to the minimum
    assert pf.weights.sum() == pytest.approx(1.0)
    share = np.exp(log_weight) / (1 + np.exp(log_weight))
    assert pf.weights[light].sum() == pytest.approx(share, rel=1e-9)  # the mode's weight is unchanged
    assert np.ptp(pf.weights[light]) <= 1e-12 * pf.weights[light].max()  # shared equally in the mode
    # The light mode's particles were drawn from its own members: they stay where it was.
    assert np.all(np.abs(pf.particles[light, 0] - 4.0) < 0.3)


@pytest.mark.parametrize(
    "changes, log_weight",
    [({"keep_modes": 0}, -20.0), ({"keep_modes": 1}, -20.0), ({}, -120.0)],  # off / only the heaviest / under the floor
)
def test_resampling_lets_a_light_mode_go(rooms, changes, log_weight):
    pf = two_modes(rooms, log_weight, **changes)
    pf.resample()
    assert not light_mode(pf).any()
    assert np.all(pf.weights == 1 / pf.n)
