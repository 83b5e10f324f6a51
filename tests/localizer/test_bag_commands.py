"""The command line with ROS bags: ``simulate --format``, ``run --bag`` (``--out-bag``,
``--map-topic``, ``--list``), ``bag-info``, and the one-line errors of bad bags."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bags import T0, write_custom_bag
from localizer.cli import main
from localizer.errors import LocalizerError
from localizer.io.ros_bag import BagReader, open_bag, read_map_topic
from localizer.io.trajectory import read_tum
from shared_data import DATA

MAP = DATA / "mit-stata" / "building_31.yaml"


def cli_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run the command line; it must fail with exit code 2 and one line on stderr."""
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def simulated(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """An 8 s drive on building 31 as a ROS 1 bag and as a ROS 2 MCAP bag."""
    out = {}
    for fmt, extra in (("ros1", []), ("ros2", ["--storage", "mcap"])):
        folder = tmp_path_factory.mktemp(fmt)
        argv = ["simulate", "--map", str(MAP), "--out", str(folder), "--duration", "8", "--format", fmt, "--seed", "3",
                "--beams", "361", "--fov", "4.71238898", "--range-max", "25", "--laser-pose", "0.15", "0.05", "-0.2"]
        assert main(argv + extra) == 0
        out[fmt] = folder
    return out


def initial_pose(folder: Path) -> list[str]:
    _, poses = read_tum(folder / "ground_truth.tum")
    return [f"{v:.6f}" for v in poses[0]]


@pytest.mark.parametrize("fmt", ["ros1", "ros2"])
def test_run_a_bag_with_its_map_topic_and_write_the_result_bag(simulated, tmp_path, capsys, fmt):
    folder = simulated[fmt]
    bag = folder / ("drive.bag" if fmt == "ros1" else "drive")
    assert (bag / "metadata.yaml").is_file() if fmt == "ros2" else bag.is_file()
    out = tmp_path / "out"
    argv = ["run", "--bag", str(bag), "--map-topic", "/map", "--out", str(out), "--out-bag", "--quiet",
            "--initial-pose", *initial_pose(folder), "--seed", "1"]  # fmt: skip
    assert main(argv) == 0
    # Stamps: the trajectory's are the ground truth's, text for text (nanoseconds, epoch time).
    est = [line.split()[0] for line in (out / "trajectory.tum").read_text().splitlines()]
    gt = [line.split()[0] for line in (folder / "ground_truth.tum").read_text().splitlines()]
    assert est == gt and est[0].startswith("17") and len(est[0].split(".")[1]) == 9
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bag"] == str(bag) and summary["scan_topic"] == "/scan"
    assert summary["odometry"] == "/tf odom -> base_link" and summary["frames"]["laser"] == "laser"
    assert summary["first_stamp_ns"] == int(gt[0].replace(".", ""))
    assert (out / "trajectory.png").is_file()
    _, est_poses = read_tum(out / "trajectory.tum")
    _, gt_poses = read_tum(folder / "ground_truth.tum")
    assert np.hypot(*(est_poses[-20:, :2] - gt_poses[-20:, :2]).T).max() < 0.2

    result = out / ("result.bag" if fmt == "ros1" else "result")
    reader = open_bag(result)
    try:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/tf"] == len(est) and counts["/amcl_pose"] == summary["updates"] == counts["/particlecloud"]
        stamps, poses = [], []
        for connection, bag_ns, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/amcl_pose":
                cov = np.asarray(msg.pose.covariance).reshape(6, 6)
                assert msg.header.frame_id == "map" and cov[0, 0] > 0 and cov[5, 5] > 0 and cov[2, 2] == 0
                poses.append((msg.pose.pose.position.x, msg.pose.pose.position.y))
            elif connection.topic == "/tf":
                (t,) = msg.transforms
                assert (t.header.frame_id, t.child_frame_id) == ("map", "odom")
                stamps.append(t.header.stamp.sec * 10**9 + t.header.stamp.nanosec)
                assert stamps[-1] == bag_ns
            elif connection.topic == "/particlecloud":
                assert 0 < len(msg.poses) <= 1000
        assert [f"{s // 10**9}.{s % 10**9:09d}" for s in stamps] == gt
        np.testing.assert_allclose(poses[-1], summary["final_estimate"]["pose"][:2], atol=1e-6)
    finally:
        reader.close()
    # A second run overwrites the result bag.
    assert main(argv) == 0


def test_bag_info_and_run_list_say_what_a_run_would_use(simulated, capsys):
    bag = simulated["ros2"] / "drive"
    assert main(["bag-info", str(bag)]) == 0
    text = capsys.readouterr().out
    assert "ROS 2 (mcap)" in text and "/scan" in text and "sensor_msgs/msg/LaserScan" in text
    assert "odom -> base_link" in text and "base_link -> laser (static)" in text
    assert "scans:    /scan (frame laser)" in text and "(0.150 m, 0.050 m, -11.5 deg)" in text
    assert "/map (with --map-topic)" in text
    assert main(["run", "--bag", str(bag), "--list"]) == 0
    assert capsys.readouterr().out == text


def test_simulate_cmu_format_is_unchanged_and_upside_down_needs_a_bag(tmp_path, capsys):
    assert main(["simulate", "--map", str(MAP), "--out", str(tmp_path / "c"), "--duration", "1"]) == 0
    assert (tmp_path / "c" / "log.log").is_file() and not (tmp_path / "c" / "drive.bag").exists()
    first = (tmp_path / "c" / "ground_truth.tum").read_text().split()[0]
    assert first == "0.012500"  # CMU logs keep their times from 0 and six decimals
    err = cli_error(capsys, ["simulate", "--map", str(MAP), "--out", str(tmp_path / "d"), "--duration", "1", "--laser-upside-down"])
    assert "upside-down" in err


def test_no_laserscan_topic(tmp_path, capsys):
    bag = write_custom_bag(tmp_path / "b", scan_topics=())
    err = cli_error(capsys, ["run", "--bag", str(bag), "--map", str(MAP), "--out", str(tmp_path / "o")])
    assert "no sensor_msgs/LaserScan topic" in err and str(bag) in err


def test_two_laserscan_topics_need_scan_topic(tmp_path, capsys):
    bag = write_custom_bag(tmp_path / "b.bag", ros=1, scan_topics=("/front/scan", "/rear/scan"))
    err = cli_error(capsys, ["run", "--bag", str(bag), "--map", str(MAP), "--out", str(tmp_path / "o")])
    assert "several sensor_msgs/LaserScan topics (/front/scan, /rear/scan): choose one with --scan-topic" in err
    with BagReader(bag, scan_topic="/rear/scan") as reader:
        assert sum(1 for r in reader if hasattr(r, "ranges")) == 2
    err = cli_error(capsys, ["run", "--bag", str(bag), "--map", str(MAP), "--out", str(tmp_path / "o"), "--scan-topic", "/scan"])
    assert "--scan-topic /scan" in err and "/front/scan, /rear/scan" in err


def test_no_transform_to_the_laser_frame(tmp_path):
    bag = write_custom_bag(tmp_path / "b", mount=False)
    with pytest.raises(LocalizerError, match=r"/scan@1700000000\.025000001: no transform from frame 'base_link' to frame "
                       r"'laser' in /tf_static or /tf.*--laser-pose"):  # fmt: skip
        list(BagReader(bag))
    with BagReader(bag, laser_pose=(0.0, 0.0, 0.0)) as reader:
        assert sum(1 for r in reader if hasattr(r, "ranges")) == 2


def test_no_odometry_chain(tmp_path):
    bag = write_custom_bag(tmp_path / "b")
    with pytest.raises(LocalizerError, match="no transform from frame 'map' to frame 'base_link' in /tf"):
        list(BagReader(bag, odom_frame="map"))


def test_scan_stamps_going_back_in_time(tmp_path, capsys):
    bag = write_custom_bag(tmp_path / "b", scan_offsets_ms=(75, 25))
    with pytest.raises(LocalizerError, match=r"/scan@1700000000\.025000001: header stamp goes back in time "
                       r"\(after 1700000000\.075000001\)"):  # fmt: skip
        list(BagReader(bag))


@pytest.mark.parametrize("fmt", ["ros1", "sqlite3", "mcap"])
def test_truncated_or_corrupt_bags(simulated, tmp_path, capsys, fmt):
    if fmt == "ros1":
        source = simulated["ros1"] / "drive.bag"
        bag = tmp_path / "cut.bag"
        bag.write_bytes(source.read_bytes()[: source.stat().st_size // 2])
    else:
        bag = write_custom_bag(tmp_path / "b") if fmt == "sqlite3" else simulated["ros2"] / "drive"
        if fmt == "mcap":
            copy = tmp_path / "cut"
            copy.mkdir()
            (copy / "metadata.yaml").write_bytes((bag / "metadata.yaml").read_bytes())
            (data,) = bag.glob("*.mcap")
            (copy / data.name).write_bytes(data.read_bytes()[: data.stat().st_size // 2])
            bag = copy
        else:
            (db,) = bag.glob("*.db3")
            db.write_bytes(b"this is not an sqlite database" * 100)
    err = cli_error(capsys, ["run", "--bag", str(bag), "--map", str(MAP), "--out", str(tmp_path / "o")])
    assert str(bag) in err and ("corrupt" in err or "truncated" in err)


def test_a_map_topic_without_a_message(tmp_path, capsys):
    bag = write_custom_bag(tmp_path / "b", empty_map=True)
    with pytest.raises(LocalizerError, match="map topic /map has no message"):
        read_map_topic(bag, "/map")
    err = cli_error(capsys, ["run", "--bag", str(bag), "--map-topic", "/maps", "--out", str(tmp_path / "o")])
    assert "--map-topic /maps: no nav_msgs/OccupancyGrid topic of that name (the bag's: /map)" in err


def test_flag_misuse_is_a_one_line_error(tmp_path, capsys):
    bag = write_custom_bag(tmp_path / "b")
    assert "--map FILE or --map-topic TOPIC" in cli_error(capsys, ["run", "--bag", str(bag), "--out", str(tmp_path / "o")])
    log_with_bag_flag = ["run", "--log", str(tmp_path / "x.log"), "--map", str(MAP), "--out", str(tmp_path / "o"), "--out-bag"]
    assert "--out-bag need --bag" in cli_error(capsys, log_with_bag_flag)
    assert "no such bag" in cli_error(capsys, ["bag-info", str(tmp_path / "missing.bag")])


def test_scans_outside_the_odometry_are_dropped_and_counted(tmp_path):
    bag = write_custom_bag(tmp_path / "b", scan_offsets_ms=(25, 75, 150))
    with BagReader(bag) as reader:
        scans = [r for r in reader if hasattr(r, "ranges")]
        assert reader.dropped == {"before": 0, "after": 1}
    assert [s.stamp_ns - T0 for s in scans] == [25_000_000, 75_000_000]
    np.testing.assert_allclose([s.odometry[0] for s in scans], [0.025, 0.075])
