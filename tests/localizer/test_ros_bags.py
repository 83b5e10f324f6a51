"""ROS bags: simulated drives written as ROS 1 / ROS 2 bags (sqlite3 and MCAP), read back as the
record stream, and localized within the CMU-log simulation table's bounds; scans (REP 117),
transforms, maps and stamps read as a ROS user expects."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bags import write_scan_bag
from localizer.core.config import FilterConfig
from localizer.core.grid_map import Map
from localizer.errors import LocalizerError
from localizer.eval.evaluate import evaluate
from localizer.experiments.sim_table import SIM_FILTER
from localizer.io.bag_writer import BagWriter
from localizer.io.records import LaserLayout, Odometry, Scan
from localizer.io.ros_bag import BagReader, read_map_topic
from localizer.io.ros_messages import GRID_TYPE, SCAN_TYPE
from localizer.io.ros_tf import (
    TransformBuffer,
    laser_mount,
    transform_matrix,
    yaw_quaternion,
)
from localizer.io.trajectory import read_tum
from localizer.replay import replay
from localizer.sim.simulator import BAG_START_NS, Simulation, SimulationConfig, simulate

#: The laser of a typical ROS robot: 270 degrees, 1081 beams, 30 m, off centre and turned.
WIDE_LASER = LaserLayout(1081, float(np.radians(270.0)), (0.2, 0.1, 0.3), 30.0)
KINDS = {"ros1": ("ros1", "sqlite3"), "ros2-sqlite3": ("ros2", "sqlite3"), "ros2-mcap": ("ros2", "mcap")}


CMU_LIKE = LaserLayout()


def drive(map: Map, laser: LaserLayout = CMU_LIKE, duration: float = 8.0, seed: int = 1) -> Simulation:
    return simulate(map, SimulationConfig.with_noise("some", duration=duration, laser=laser), seed=seed)


def localize(map: Map, sim: Simulation, log: Path, out: Path, seed: int = 1) -> dict:
    """Track the drive from a bag (the simulation table's filter and start) and evaluate it."""
    config = FilterConfig().updated({**SIM_FILTER, "seed": seed})
    init = config.initialization
    initial = sim.scan_truth[0] + np.random.default_rng(seed).normal(0.0, [init.sigma_xy, init.sigma_xy, init.sigma_theta])
    with BagReader(log) as records:
        result = replay(map, records, config, initial_pose=initial, tum_path=out / "est.tum", keep_ranges=False)
    assert result.scans == len(sim.scan_times)
    assert result.ranges.shape[0] == 1  # streamed: only the last scan kept
    return evaluate(*read_tum(out / "ground_truth.tum"), *read_tum(out / "est.tum")).metrics()


def assert_within_table_bounds(metrics: dict) -> None:
    # Issue 6's target for "some" noise (the level of these drives): position RMSE under 5 cm and
    # heading RMSE under 1 degree after convergence; the test's own copy, not the package's table.
    position, heading = 0.05, 1.0
    after = metrics["after_convergence"]
    assert metrics["convergence"]["converged"]
    assert after["ate_position_m"]["rmse"] < position
    assert after["ate_heading_deg"]["rmse"] < heading


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_simulated_bag_localizes_within_the_simulation_tables_bounds(wean_map, tmp_path, kind):
    fmt, storage = KINDS[kind]
    sim = drive(wean_map)
    log = sim.write(tmp_path, fmt, map=wean_map, storage=storage)
    assert log.is_file() if fmt == "ros1" else (log / "metadata.yaml").is_file()
    if storage == "mcap":
        assert list(log.glob("*.mcap"))
    assert_within_table_bounds(localize(wean_map, sim, log, tmp_path))


@pytest.mark.parametrize("fmt, upside_down", [("ros2", False), ("ros1", True)])
def test_a_wide_laser_off_centre_and_turned_or_upside_down_localizes(wean_map, tmp_path, fmt, upside_down):
    sim = drive(wean_map, WIDE_LASER)
    log = sim.write(tmp_path, fmt, map=wean_map, upside_down=upside_down)
    assert_within_table_bounds(localize(wean_map, sim, log, tmp_path))


@pytest.mark.parametrize("upside_down", [False, True])
def test_the_bags_scans_are_the_simulations_with_exact_stamps(basement_map, tmp_path, upside_down):
    sim = drive(basement_map, WIDE_LASER, duration=2.0)
    log = sim.write(tmp_path, "ros2", upside_down=upside_down)
    with BagReader(log) as reader:
        records = list(reader)
        assert reader.laser_frame == "laser" and reader.dropped == {"before": 0, "after": 0}
    scans = [r for r in records if isinstance(r, Scan)]
    truth = [r for r in sim.records() if isinstance(r, Scan)]
    assert len(scans) == len(truth) and any(isinstance(r, Odometry) for r in records)
    expected_ns = BAG_START_NS + np.round(sim.scan_times * 1e9).astype(np.int64)
    assert [s.stamp_ns for s in scans] == [int(v) for v in expected_ns]
    for got, want in zip(scans, truth):
        assert got.source.endswith(f":/scan@{got.stamp_ns // 10**9}.{got.stamp_ns % 10**9:09d}")
        np.testing.assert_allclose(got.laser_pose, WIDE_LASER.offset, atol=1e-9)
        np.testing.assert_allclose(got.angles, want.angles, atol=1e-6)  # float32 angle fields
        np.testing.assert_allclose(got.ranges, np.minimum(want.ranges, WIDE_LASER.max_range), rtol=1e-6)
        assert np.abs(got.odometry[:2] - want.odometry[:2]).max() < 0.02  # interpolated between odometry readings
    # The ground truth keeps the same stamps, to the nanosecond, in its text.
    first = (tmp_path / "ground_truth.tum").read_text().split()[0]
    assert first == f"{expected_ns[0] // 10**9}.{expected_ns[0] % 10**9:09d}"


def only_scan(path: Path, **kwargs: object) -> Scan:
    with BagReader(path, **kwargs) as reader:  # type: ignore[arg-type]
        scans = [r for r in reader if isinstance(r, Scan)]
    assert len(scans) == 1
    return scans[0]


def test_rep117_readings_and_a_negative_increment(tmp_path):
    raw = [1.0, np.inf, -np.inf, np.nan, 50.0, 0.01, 2.5]
    path = write_scan_bag(tmp_path / "b", raw, angle_min=0.6, increment=-0.2, range_min=0.05, range_max=10.0)
    scan = only_scan(path)
    # Beams come back in increasing angle: the message's order reversed.
    np.testing.assert_allclose(scan.angles, [0.6 - 0.2 * k for k in range(7)][::-1], atol=1e-6)
    expected = [2.5, np.nan, 10.0, np.nan, np.nan, 10.0, 1.0]  # +inf and > range_max: max reading; -inf, NaN, < min: none
    np.testing.assert_array_equal(np.isnan(scan.ranges), np.isnan(expected))
    np.testing.assert_allclose(scan.ranges[~np.isnan(scan.ranges)], [2.5, 10.0, 10.0, 1.0])
    assert scan.range_min == pytest.approx(0.05) and scan.range_max == 10.0
    # The odometry is interpolated to the scan's stamp, a quarter of the way between two transforms.
    np.testing.assert_allclose(scan.odometry, [0.25, 0.5, 0.1], atol=1e-9)
    np.testing.assert_allclose(scan.laser_pose, [0.1, 0.0, 0.5], atol=1e-9)


def test_an_upside_down_laser_flips_the_beams(tmp_path):
    path = write_scan_bag(tmp_path / "b.bag", [1.0, 2.0, 3.0], angle_min=-0.1, increment=0.1, range_min=0.0,
                          range_max=10.0, roll=np.pi, ros=1)  # fmt: skip
    scan = only_scan(path)
    np.testing.assert_allclose(scan.angles, [-0.1, 0.0, 0.1], atol=1e-6)
    np.testing.assert_allclose(scan.ranges, [3.0, 2.0, 1.0])  # the beam at +0.1 in the laser points at -0.1
    np.testing.assert_allclose(scan.laser_pose, [0.1, 0.0, 0.5], atol=1e-9)


def test_laser_pose_flag_overrides_the_bags_mount(tmp_path):
    path = write_scan_bag(tmp_path / "b", [1.0, 2.0], angle_min=0.0, increment=0.1, range_min=0.0, range_max=5.0)
    np.testing.assert_allclose(only_scan(path, laser_pose=(0.3, -0.1, 1.0)).laser_pose, [0.3, -0.1, 1.0])


def test_transform_buffer_interpolates_and_composes_a_chain():
    tf = TransformBuffer()
    tf.add("odom", "base_footprint", 0, (0.0, 0.0, 0.0), yaw_quaternion(0.0), static=False)
    tf.add("odom", "base_footprint", 10, (2.0, 0.0, 0.0), yaw_quaternion(np.pi / 2), static=False)
    tf.add("base_footprint", "base_link", 0, (0.0, 1.0, 0.0), yaw_quaternion(0.0), static=True)
    matrix = tf.lookup("odom", "base_link", 5)
    yaw = np.pi / 4  # slerp halfway
    np.testing.assert_allclose(matrix[:2, 3], [1.0 - np.sin(yaw), np.cos(yaw)], atol=1e-12)
    assert np.arctan2(matrix[1, 0], matrix[0, 0]) == pytest.approx(yaw)
    inverse = tf.lookup("base_link", "odom", 5)
    np.testing.assert_allclose(inverse @ matrix, np.eye(4), atol=1e-12)
    assert tf.lookup("odom", "base_link", 11) is None  # never extrapolated
    with pytest.raises(LocalizerError, match="odom -> base_footprint.*goes back in time"):
        tf.add("odom", "base_footprint", 3, (0.0, 0.0, 0.0), yaw_quaternion(0.0), static=False)
    upside_down = laser_mount(transform_matrix((0.1, 0.2, 0.3), yaw_quaternion(0.5, roll=np.pi)))
    np.testing.assert_allclose(upside_down[0], [0.1, 0.2, 0.5], atol=1e-12)
    assert upside_down[1]


def test_an_occupancy_grid_with_origin_yaw_round_trips(basement_map, tmp_path):
    # The basement's origin yaw is 3.14; the topic holds -1 / 0 / 100.
    sim = drive(basement_map, duration=0.5)
    log = sim.write(tmp_path, "ros1", map=basement_map)
    grid = read_map_topic(log, "/map")
    assert grid.origin == pytest.approx(basement_map.origin, abs=1e-9) and grid.origin[2] == pytest.approx(3.14)
    assert grid.resolution == pytest.approx(basement_map.resolution)
    for mask in ("occupied", "free", "unknown"):
        np.testing.assert_array_equal(getattr(grid, mask), getattr(basement_map, mask))


def test_occupancy_values_use_the_map_server_thresholds(tmp_path):
    occupied = np.zeros((2, 3), dtype=bool)
    source = Map.from_occupancy(occupied, 0.1, (1.0, 2.0, 0.5))
    path = tmp_path / "m"
    with BagWriter(path, 2) as bag:
        bag.add_topic("/map", GRID_TYPE)
        msg = bag.messages.occupancy_grid(5, "map", source)
        msg.data[:] = np.array([-1, 0, 19, 50, 65, 66], dtype=np.int8)  # row-major from the origin
        bag.write("/map", 5, msg)
    grid = read_map_topic(path, "/map")
    np.testing.assert_array_equal(grid.unknown, [[True, False, False], [True, True, False]])
    np.testing.assert_array_equal(grid.free, [[False, True, True], [False, False, False]])
    np.testing.assert_array_equal(grid.occupied, [[False, False, False], [False, False, True]])
    assert grid.origin == pytest.approx((1.0, 2.0, 0.5))


def test_odometry_topic_without_tf_and_a_given_laser_pose(basement_map, tmp_path):
    sim = drive(basement_map, duration=1.0)
    path = tmp_path / "odom_only"
    with BagWriter(path, 2) as bag:
        m = bag.messages
        bag.add_topic("/odom", "nav_msgs/msg/Odometry")
        bag.add_topic("/base_scan", SCAN_TYPE)
        laser = sim.config.laser
        stamps = BAG_START_NS + np.round(sim.times * 1e9).astype(np.int64)
        scan = 0
        for stamp, is_scan, pose in zip(stamps, sim.is_scan, sim.odometry):
            if is_scan:
                bag.write("/base_scan", stamp, m.laser_scan(stamp, "laser", sim.ranges[scan], laser.angles()[0],
                                                          laser.fov / laser.beams, 0.0, laser.max_range))  # fmt: skip
                scan += 1
            else:
                bag.write("/odom", stamp, m.odometry(stamp, "odom", "base_footprint", pose))
    with pytest.raises(LocalizerError, match="no transform from frame 'base_footprint' to frame 'laser'.*--laser-pose"):
        list(BagReader(path))
    with BagReader(path, laser_pose=laser.offset) as reader:
        scans = [r for r in reader if isinstance(r, Scan)]
        assert reader.odom_topic == "/odom" and reader.base_frame == "base_footprint"
    assert len(scans) == len(sim.scan_times)
    truth = sim.odometry[sim.is_scan]
    assert max(np.abs(s.odometry[:2] - t[:2]).max() for s, t in zip(scans, truth)) < 0.02
    np.testing.assert_allclose(scans[0].laser_pose, laser.offset)
