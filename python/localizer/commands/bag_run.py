"""The ROS bag side of ``localizer run`` (``--bag``): its flags, the reader, ``--out-bag``.

Not a subcommand of its own: :mod:`localizer.commands.run` registers these flags and calls in
here when ``--bag`` is given.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from localizer.errors import LocalizerError
from localizer.replay import ReplayStep

if TYPE_CHECKING:  # rosbags is imported by a bag run only: a CMU log run starts without it
    from localizer.io.bag_writer import ResultBag
    from localizer.io.ros_bag import BagReader


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of a bag run (and ``--map-topic``, ``--out-bag``, ``--list``)."""
    group = parser.add_argument_group("ROS bags (--bag)")
    group.add_argument("--map-topic", metavar="TOPIC",
                       help="take the map from this nav_msgs/OccupancyGrid topic of the bag instead of --map")
    group.add_argument("--scan-topic", metavar="TOPIC", help="sensor_msgs/LaserScan topic (default: the bag's only one)")
    group.add_argument("--odom-topic", metavar="TOPIC",
                       help="odometry from this nav_msgs/Odometry topic instead of the /tf chain --odom-frame -> --base-frame")
    group.add_argument("--odom-frame", default="odom", help="odometry frame of the /tf chain (default odom)")
    group.add_argument("--base-frame", help="robot frame (default base_link, or the odometry messages' child_frame_id)")
    group.add_argument("--laser-pose", type=float, nargs=3, metavar=("X", "Y", "YAW"),
                       help="the laser's mount on the robot (metres, radians), instead of the bag's /tf_static")
    group.add_argument("--out-bag", action="store_true",
                       help="also write /amcl_pose, /particlecloud and /tf map -> odom to DIR/result.bag (ROS 2: DIR/result/)")
    group.add_argument("--list", action="store_true", help="print what the bag holds and what run would use, and stop")


def check_arguments(args: argparse.Namespace) -> None:
    """The bag flags make sense together (the one-line errors of a misuse)."""
    bag_only = {"--map-topic": args.map_topic, "--scan-topic": args.scan_topic, "--odom-topic": args.odom_topic,
                "--base-frame": args.base_frame, "--laser-pose": args.laser_pose, "--out-bag": args.out_bag or None,
                "--list": args.list or None}  # fmt: skip
    if args.bag is None:
        given = [flag for flag, value in bag_only.items() if value is not None]
        if given:
            raise LocalizerError(f"{', '.join(given)} need --bag")
        return
    if not args.list and (args.map is None) == (args.map_topic is None):
        raise LocalizerError("give the map as --map FILE or --map-topic TOPIC (one of them)")
    if not args.list and args.out is None:
        raise LocalizerError("--out DIR is needed")


def open_reader(args: argparse.Namespace) -> BagReader:
    """The bag's record stream, as the flags configure it."""
    from localizer.io.ros_bag import BagReader

    return BagReader(args.bag, scan_topic=args.scan_topic, odom_topic=args.odom_topic, odom_frame=args.odom_frame,
                     base_frame=args.base_frame, laser_pose=args.laser_pose)  # fmt: skip


def scan_count(reader: BagReader) -> int:
    """Messages on the scan topic (from the bag's index; for progress bars)."""
    return sum(c.msgcount for c in reader.reader.connections if c.topic == reader.scan_topic)


class ResultRecorder:
    """An ``on_scan`` callback that writes the run into a bag of the input's kind (``--out-bag``).

    ``/tf`` map -> odom at every scan, ``/amcl_pose`` and ``/particlecloud`` after every update,
    each stamped with the scan's header stamp.
    """

    def __init__(self, out_dir: Path, reader: BagReader) -> None:
        from localizer.io.bag_writer import result_bag_path

        self.path = result_bag_path(out_dir, reader.ros)
        self.reader = reader
        self.bag: ResultBag | None = None

    def __call__(self, step: ReplayStep) -> None:
        scan = step.scan
        if scan.stamp_ns is None:
            raise LocalizerError(f"{scan.source}: a scan without an exact stamp cannot go into a bag")
        if self.bag is None:
            from localizer.io.bag_writer import ResultBag

            storage = self.reader.storage if self.reader.ros == 2 else "sqlite3"
            self.bag = ResultBag(self.path, self.reader.ros, storage, odom_frame=self.reader.odom_frame).__enter__()
        self.bag.scan(scan.stamp_ns, step.pose, scan.odometry)
        if step.updated and step.estimate is not None:
            self.bag.update(scan.stamp_ns, step.estimate.pose, step.estimate.covariance, step.filter.particles)

    def close(self) -> None:
        if self.bag is not None:
            self.bag.__exit__(None, None, None)
            self.bag = None


def summary(reader: BagReader) -> dict[str, Any]:
    """What summary.json says about the bag and how it was read."""
    return {
        "bag": str(reader.path),
        "bag_format": f"ros{reader.ros}" + ("" if reader.ros == 1 else f" {reader.storage}"),
        "scan_topic": reader.scan_topic,
        "odometry": reader.odom_topic or f"/tf {reader.odom_frame} -> {reader.base_frame}",
        "frames": {"odom": reader.odom_frame, "base": reader.base_frame, "laser": reader.laser_frame},
        "laser_pose": None if reader.laser_pose is None else [float(v) for v in reader.laser_pose],
        "scans_dropped": dict(reader.dropped),
    }

