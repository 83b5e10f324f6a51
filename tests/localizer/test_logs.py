"""CMU log reader and writer: the real Wean Hall logs, malformed lines, round trips."""

from __future__ import annotations

import dataclasses
import gzip
import math
from pathlib import Path

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.core.se2 import compose
from localizer.io.cmu_log import CMU_LASER, read_cmu_log, write_cmu_log
from localizer.io.records import Odometry, Scan

from shared_data import DATA

CMU = DATA / "cmu-wean"


def _count_kinds(path: Path) -> tuple[int, int]:
    """Independent count of O and L lines, straight from the text."""
    with gzip.open(path, "rt") as f:
        kinds = [line[:1] for line in f]
    return kinds.count("O"), kinds.count("L")


@pytest.mark.parametrize("name", ["robotdata1.log.gz", "robotdata2.log.gz"])
def test_real_logs(name: str) -> None:
    path = CMU / name
    records = list(read_cmu_log(path))
    odometry = [r for r in records if isinstance(r, Odometry)]
    scans = [r for r in records if isinstance(r, Scan)]
    assert (len(odometry), len(scans)) == _count_kinds(path)
    assert len(scans) > 0
    times = np.array([r.stamp for r in records])
    assert np.all(np.diff(times) >= 0)
    assert [r.source for r in records] == [f"{path}:{i}" for i in range(1, len(records) + 1)]
    with gzip.open(path, "rt") as f:
        laser_lines = [line.split() for line in f if line.startswith("L")]
    for scan, fields in zip(scans, laser_lines):
        assert scan.ranges.shape == (CMU_LASER.beams,)
        assert scan.ranges.min() >= 0
        np.testing.assert_array_equal(scan.angles, CMU_LASER.angles())
        assert (scan.range_min, scan.range_max) == (0.0, CMU_LASER.max_range)
        np.testing.assert_array_equal(scan.laser_pose, CMU_LASER.offset)
        # The line's laser pose is 25 cm ahead of its robot pose (interpolated poses: to within 1 cm).
        robot = np.array([float(fields[1]) / 100, float(fields[2]) / 100, float(fields[3])])
        laser = np.array([float(fields[4]) / 100, float(fields[5]) / 100])
        np.testing.assert_allclose(scan.odometry, robot)
        heading = np.array([math.cos(robot[2]), math.sin(robot[2])])
        assert (laser - robot[:2]) @ heading == pytest.approx(CMU_LASER.offset[0], abs=0.01)
    # Metres, not centimetres: the robot moves tens of metres, not thousands.
    travel = np.linalg.norm(np.diff([r.pose[:2] for r in odometry], axis=0), axis=1).sum()
    assert 5.0 < travel < 500.0
    # Saturated readings lie at 8183..8191 cm, i.e. within 10 cm above the nominal max range.
    all_ranges = np.concatenate([s.ranges for s in scans])
    saturated = all_ranges[all_ranges >= CMU_LASER.max_range]
    assert saturated.size > 0 and saturated.max() < CMU_LASER.max_range + 0.1
    assert np.all(all_ranges[all_ranges < CMU_LASER.max_range] < 60.0)  # a gap below saturation


def test_first_records_in_metres() -> None:
    first = next(iter(read_cmu_log(CMU / "robotdata1.log.gz")))
    assert isinstance(first, Scan)
    np.testing.assert_allclose(first.odometry, [-0.94234001, -1.39953995, -1.342158])
    np.testing.assert_allclose(first.ranges[:3], [0.66, 0.66, 0.66])


def test_laser_layout() -> None:
    angles = CMU_LASER.angles()
    assert angles.shape == (180,)
    assert angles[0] == pytest.approx(-math.pi / 2)
    assert angles[-1] == pytest.approx(math.radians(89))
    assert CMU_LASER.offset == (0.25, 0.0, 0.0)
    assert CMU_LASER.max_range == pytest.approx(81.83)


def _records(rng: np.random.Generator) -> list:
    records: list = []
    for i in range(20):
        pose = rng.uniform([-50, -50, -math.pi], [50, 50, math.pi])
        if i % 3:
            records.append(Odometry(stamp=0.1 * i, pose=pose))
        else:
            records.append(CMU_LASER.scan(0.1 * i, rng.uniform(0, 81.83, 180), pose))
    return records


@pytest.mark.parametrize("name", ["log.log", "log.log.gz"])
def test_round_trip(tmp_path: Path, name: str) -> None:
    records = _records(np.random.default_rng(3))
    assert write_cmu_log(tmp_path / name, records) == len(records)
    back = list(read_cmu_log(tmp_path / name))
    assert len(back) == len(records)
    for a, b in zip(records, back):
        assert type(a) is type(b)
        assert b.stamp == pytest.approx(a.stamp, abs=1e-6)
        if isinstance(a, Scan):
            np.testing.assert_allclose(b.odometry, a.odometry, atol=1e-7)
            np.testing.assert_array_equal(b.laser_pose, a.laser_pose)
            np.testing.assert_allclose(b.ranges, a.ranges, atol=1e-5)
        else:
            np.testing.assert_allclose(b.pose, a.pose, atol=1e-7)
    assert [r.source for r in back] == [f"{tmp_path / name}:{i}" for i in range(1, len(records) + 1)]


def test_the_laser_pose_of_each_line_is_the_odometry_pose_composed_with_the_mount(tmp_path: Path) -> None:
    scan = CMU_LASER.scan(1.0, np.full(180, 2.0), np.array([1.0, 2.0, 0.5]))
    write_cmu_log(tmp_path / "one.log", [scan])
    fields = (tmp_path / "one.log").read_text().split()
    laser = compose(scan.odometry, np.array(CMU_LASER.offset))
    np.testing.assert_allclose([float(fields[4]) / 100, float(fields[5]) / 100, float(fields[6])], laser, atol=1e-8)


def test_a_laser_elsewhere_on_the_robot_than_the_layout_says_is_refused(tmp_path: Path) -> None:
    moved = CMU_LASER.scan(1.0, np.full(180, 2.0), np.zeros(3))
    write_cmu_log(tmp_path / "moved.log", [moved])
    elsewhere = dataclasses.replace(CMU_LASER, offset=(-0.1, 0.0, 0.0))
    with pytest.raises(LocalizerError, match=r"moved\.log:1: the log's laser sits at \(0\.250, 0\.000\) m"):
        list(read_cmu_log(tmp_path / "moved.log", laser=elsewhere))
    assert len(list(read_cmu_log(tmp_path / "moved.log"))) == 1


def test_a_scan_of_another_beam_count_names_its_line(tmp_path: Path) -> None:
    write_cmu_log(tmp_path / "short.log", [CMU_LASER.scan(1.0, np.full(180, 2.0), np.zeros(3))])
    with pytest.raises(LocalizerError, match=r"short\.log:1: a scan has 180 ranges but the laser has 90 beams"):
        list(read_cmu_log(tmp_path / "short.log", laser=dataclasses.replace(CMU_LASER, beams=90)))


BAD_LINES = [
    "O 1 2 3",  # too few numbers
    "O 1 2 x 4",  # not a number
    "L 1 2 3 4 5 6 7",  # no ranges
    "L 1 2 3 4 5 6 -7 8",  # negative range
    "O 1 2 nan 4",  # not finite
    "X 1 2 3 4",  # unknown record type
]


@pytest.mark.parametrize("bad", BAD_LINES)
def test_malformed_line_names_file_and_line(tmp_path: Path, bad: str) -> None:
    path = tmp_path / "bad.log"
    path.write_text("O 0 0 0 0.0\n\n" + bad + "\nO 1 0 0 0.1\n")
    with pytest.raises(LocalizerError, match=r"bad\.log:3: malformed"):
        list(read_cmu_log(path))
    reader = read_cmu_log(path, skip_bad_lines=True)
    records = list(reader)
    assert [r.source for r in records] == [f"{path}:1", f"{path}:4"]
    assert reader.bad_lines == [3]


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(LocalizerError, match="no such log file"):
        read_cmu_log(tmp_path / "nope.log")


def test_truncated_gzip(tmp_path: Path) -> None:
    data = (CMU / "robotdata1.log.gz").read_bytes()
    path = tmp_path / "cut.log.gz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LocalizerError, match="cannot read"):
        list(read_cmu_log(path))
