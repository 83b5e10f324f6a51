"""The simulator: collision-free smooth drives, odometry drift, scan noise, the written log."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

from localizer.sim.demo_map import build_demo_map
from rangelib.reference import reference_ranges
from localizer.io.cmu_log import CMU_LASER, read_cmu_log
from localizer.io.records import LaserLayout, Odometry, Scan
from localizer.io.maps import load_map
from localizer.core.se2 import compose, relative, wrap_angle
from localizer.sim.simulator import NOISE_LEVELS, ScanNoise, SimulationConfig, simulate
from localizer.io.trajectory import read_tum

from shared_data import DATA

BASEMENT = DATA / "mit-stata" / "basement_fixed.map.yaml"


@pytest.fixture(scope="module")
def floor():
    return build_demo_map(3)


@pytest.fixture(scope="module")
def runs(floor):
    """The same drive (same seed) at each noise level."""
    return {level: simulate(floor, SimulationConfig.with_noise(level, duration=40.0), seed=5) for level in NOISE_LEVELS}


def _maps():
    maps = [pytest.param("floor", id="demo-floor")]
    if BASEMENT.exists():
        maps.append(pytest.param("basement", id="basement-yaw-3.14"))
    return maps


@pytest.fixture(scope="module")
def basement():
    return load_map(BASEMENT)


@pytest.mark.parametrize("which", _maps())
def test_path_is_collision_free_with_clearance(which, request):
    map = request.getfixturevalue(which)
    config = SimulationConfig.with_noise("none", duration=30.0)
    sim = simulate(map, config, seed=1)
    distance = ndimage.distance_transform_edt(map.free) * map.resolution
    rows, cols, inside = map.cell_index(sim.truth[:, :2])
    assert inside.all()
    assert map.free[rows, cols].all()
    # Distances are between cell centres: allow one cell.
    assert distance[rows, cols].min() >= config.clearance - map.resolution
    # The laser, 25 cm ahead, is inside the free space too.
    laser = compose(sim.truth, np.array(CMU_LASER.offset))
    assert map.is_free(laser[:, :2]).all()


def test_speed_and_turn_rate_are_bounded_and_the_robot_moves(runs):
    sim = runs["none"]
    dt = np.diff(sim.times)
    step = np.diff(sim.truth, axis=0)
    speed = np.hypot(step[:, 0], step[:, 1]) / dt
    turn = np.abs(wrap_angle(step[:, 2])) / dt
    config = sim.config
    assert speed.max() <= config.speed * (1 + 1e-6)
    assert turn.max() <= config.max_turn_rate * (1 + 1e-6)
    assert speed.sum() * dt.mean() > 0.5 * config.speed * config.duration  # it drives, mostly at speed
    # It drives forwards along its heading (a differential drive: no sideways slip beyond what
    # sampling a curve at discrete times gives).
    delta = relative(sim.truth[:-1], sim.truth[1:])
    assert np.all(np.abs(delta[:, 1]) <= 0.05 * np.hypot(delta[:, 0], delta[:, 1]) + 1e-9)
    assert np.all(delta[:, 0] >= -1e-9)


def test_rates_and_timestamps(runs):
    sim = runs["some"]
    assert np.all(np.diff(sim.times) > 0)
    odometry_dt = np.diff(sim.times[~sim.is_scan])
    scan_dt = np.diff(sim.scan_times)
    np.testing.assert_allclose(odometry_dt, 1 / sim.config.odometry_rate, rtol=1e-6)
    np.testing.assert_allclose(scan_dt, 1 / sim.config.scan_rate, rtol=1e-6)
    assert sim.ranges.shape == (sim.is_scan.sum(), CMU_LASER.beams)


def test_noiseless_odometry_increments_equal_the_truth(runs):
    sim = runs["none"]
    np.testing.assert_allclose(relative(sim.odometry[:-1], sim.odometry[1:]), relative(sim.truth[:-1], sim.truth[1:]), atol=1e-9)
    np.testing.assert_allclose(sim.odometry[0], 0.0)


def test_same_seed_same_run_other_seed_other_path(floor, runs):
    config = SimulationConfig.with_noise("some", duration=40.0)
    again = simulate(floor, config, seed=5)
    np.testing.assert_array_equal(again.truth, runs["some"].truth)
    np.testing.assert_array_equal(again.ranges, runs["some"].ranges)
    np.testing.assert_array_equal(runs["none"].truth, runs["more"].truth)  # noise does not change the path
    assert not np.allclose(simulate(floor, config, seed=6).truth[:, :2], again.truth[:, :2])


def _increment_errors(sim):
    """Odometry increment minus the (bias-scaled) true increment, per sqrt(distance)."""
    true = relative(sim.truth[:-1], sim.truth[1:])
    seen = relative(sim.odometry[:-1], sim.odometry[1:])
    d = np.hypot(true[:, 0], true[:, 1])
    moving = d > 1e-3
    return true[moving], seen[moving], d[moving]


@pytest.mark.parametrize("level", ["some", "more"])
def test_odometry_noise_matches_its_parameters(runs, level):
    noise = NOISE_LEVELS[level][0]
    true, seen, d = _increment_errors(runs[level])
    forward = (seen[:, 0] - (1 + noise.scale_bias) * true[:, 0]) / np.sqrt(d)
    sideways = (seen[:, 1] - (1 + noise.scale_bias) * true[:, 1]) / np.sqrt(d)
    assert np.std(forward) == pytest.approx(noise.sigma_trans, rel=0.1)
    assert np.std(sideways) == pytest.approx(noise.sigma_lateral, rel=0.1)
    assert abs(np.mean(forward)) < 4 * noise.sigma_trans / np.sqrt(len(d))
    # The bias: over the run the odometry reports (1 + scale_bias) times the distance.
    total = true[:, 0].sum()
    assert seen[:, 0].sum() / total == pytest.approx(1 + noise.scale_bias, abs=4 * noise.sigma_trans / np.sqrt(total))


def test_odometry_drift_grows_with_the_level(runs):
    def drift(sim):
        # Odometry placed at the true start pose: how far it ends from the truth.
        anchored = compose(np.repeat(sim.truth[:1], len(sim.odometry), axis=0), relative(sim.odometry[:1], sim.odometry))
        return np.hypot(*(anchored[-1, :2] - sim.truth[-1, :2])), abs(wrap_angle(anchored[-1, 2] - sim.truth[-1, 2]))

    none, some, more = (drift(runs[level]) for level in ("none", "some", "more"))
    assert none[0] < 1e-6 and none[1] < 1e-6
    assert some[0] < more[0] and some[1] < more[1]
    assert some[0] > 0.05  # drift that a filter has to correct


def test_noiseless_scans_are_the_exact_ray_cast(floor):
    config = dataclasses.replace(SimulationConfig.with_noise("none", duration=10.0), laser=LaserLayout(90, 4.0, (0.2, 0.05, 0.1), 30.0))
    sim = simulate(floor, config, seed=2)
    # Against the numpy reference caster (not the compiled Bresenham the simulator itself uses):
    # one ray per beam from the true laser pose.
    laser_poses = compose(sim.scan_truth, np.array(config.laser.offset))
    angles = config.laser.angles()
    rays = np.repeat(laser_poses, len(angles), axis=0)
    rays[:, 2] += np.tile(angles, len(laser_poses))
    expected = reference_ranges(floor.grid, 30.0, rays).reshape(len(laser_poses), len(angles))
    # The log's ranges are float32 of metres (up to 30 m: ~2e-6 m apart).
    np.testing.assert_allclose(sim.ranges, expected, rtol=0, atol=1e-5)
    assert sim.ranges.shape == (len(sim.scan_times), 90)


def test_scan_noise_follows_the_mixture():
    noise = ScanNoise(sigma=0.05, short_rate=0.1, max_rate=0.05, random_rate=0.08)
    rng = np.random.default_rng(0)
    exact = np.full(400_000, 6.0)
    z = noise.apply(exact, 30.0, rng)
    assert z.min() >= 0 and z.max() <= 30.0
    assert np.mean(z == 30.0) == pytest.approx(noise.max_rate, abs=0.003)
    near = np.abs(z - 6.0) < 0.25  # hits (5 sigma) plus the few short/random readings that land there
    expected_near = 1 - noise.short_rate - noise.max_rate - noise.random_rate
    assert np.mean(near) == pytest.approx(expected_near + noise.random_rate * 0.5 / 30 + noise.short_rate * (0.25 / 6) ** 2, abs=0.003)
    assert np.std(z[near] - 6.0) == pytest.approx(noise.sigma, rel=0.05)
    short = (z < 5.75)
    # Short readings (linear density on [0, 6]) plus random ones below 5.75 m.
    assert np.mean(short) == pytest.approx(noise.short_rate * (1 - (0.25 / 6) ** 2) + noise.random_rate * 5.75 / 30, abs=0.004)
    # Beams that hit nothing read max range whatever the Gaussian noise.
    assert np.all(ScanNoise(sigma=0.5).apply(np.full(100, 30.0), 30.0, rng) == 30.0)


def test_scan_noise_rejects_bad_rates():
    from localizer.errors import LocalizerError

    with pytest.raises(LocalizerError):
        ScanNoise(short_rate=0.6, random_rate=0.6)
    with pytest.raises(LocalizerError):
        ScanNoise(sigma=-1)


def test_written_log_round_trips_through_the_reader(floor, runs, tmp_path):
    sim = runs["some"]
    sim.write(tmp_path)
    records = list(read_cmu_log(tmp_path / "log.log"))
    assert len(records) == len(sim.times)
    odometry = [r for r in records if isinstance(r, Odometry)]
    scans = [r for r in records if isinstance(r, Scan)]
    assert len(scans) == sim.is_scan.sum() and len(odometry) == (~sim.is_scan).sum()
    np.testing.assert_allclose([r.stamp for r in records], sim.times, atol=1e-6)
    poses = np.array([r.odometry if isinstance(r, Scan) else r.pose for r in records])
    np.testing.assert_allclose(poses[:, :2], sim.odometry[:, :2], atol=1e-7)
    np.testing.assert_allclose(wrap_angle(poses[:, 2] - sim.odometry[:, 2]), 0, atol=1e-8)
    np.testing.assert_allclose(np.array([s.ranges for s in scans]), sim.ranges, atol=1e-5)
    np.testing.assert_array_equal(np.array([s.laser_pose for s in scans]), np.tile(CMU_LASER.offset, (len(scans), 1)))
    times, truth = read_tum(tmp_path / "ground_truth.tum")
    np.testing.assert_allclose(times, sim.scan_times, atol=1e-6)
    np.testing.assert_allclose(truth[:, :2], sim.scan_truth[:, :2], atol=1e-6)
    assert (tmp_path / "simulation.json").exists()


def test_kidnapping_teleports_the_truth_but_not_the_odometry(floor):
    config = SimulationConfig.with_noise("none", duration=20.0, kidnap_at=8.0)
    sim = simulate(floor, config, seed=4)
    step = np.hypot(*np.diff(sim.truth[:, :2], axis=0).T)
    jumps = np.flatnonzero(step > 0.5)
    assert len(jumps) == 1
    assert sim.times[jumps[0]] < 8.0 <= sim.times[jumps[0] + 1]
    odometry_step = relative(sim.odometry[jumps[0]], sim.odometry[jumps[0] + 1])
    np.testing.assert_allclose(odometry_step, 0.0, atol=1e-12)
    # Elsewhere the (noiseless) odometry follows the truth.
    true = relative(sim.truth[:-1], sim.truth[1:])
    seen = relative(sim.odometry[:-1], sim.odometry[1:])
    others = np.arange(len(true)) != jumps[0]
    np.testing.assert_allclose(seen[others], true[others], atol=1e-9)
    assert floor.is_free(sim.truth[:, :2]).all()


def test_kidnap_time_outside_the_drive_is_an_error(floor):
    from localizer.errors import LocalizerError

    with pytest.raises(LocalizerError, match="kidnap"):
        simulate(floor, SimulationConfig.with_noise("none", duration=5.0, kidnap_at=7.0))
