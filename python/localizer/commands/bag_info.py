"""``localizer bag-info PATH``: what a ROS bag holds and what ``localizer run --bag`` would use.

The same as ``localizer run --bag PATH --list``: topics, types, message counts and frames, the
tf tree, and the run's choices (scan topic, odometry, laser mount, map topics), or why a run
would stop. Exits 2 when a run would stop.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from localizer.errors import LocalizerError
from localizer.io.ros_bag_info import BagInfo, inspect_bag
from localizer.io.trajectory import format_stamp_ns


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bag-info",
        help="list a ROS bag's topics and frames, and what `run --bag` would use",
        description="Print the topics, message types, counts and frames of a ROS 1 .bag or ROS 2 bag "
        "directory, its tf tree, and which scan topic, odometry and laser mount `localizer run --bag` "
        "would use (the same flags choose).",
    )
    parser.add_argument("bag", type=Path, metavar="PATH", help="ROS 1 .bag file or ROS 2 bag directory")
    parser.add_argument("--scan-topic", help="sensor_msgs/LaserScan topic (default: the bag's only one)")
    parser.add_argument("--odom-topic", help="nav_msgs/Odometry topic instead of /tf")
    parser.add_argument("--odom-frame", default="odom", help="odometry frame of the /tf chain (default odom)")
    parser.add_argument("--base-frame", help="robot frame (default base_link)")
    parser.set_defaults(func=run, laser_pose=None)


def format_info(info: BagInfo, laser_pose: list[float] | None = None) -> str:
    """The report's text."""
    seconds = (info.end_ns - info.start_ns) / 1e9
    span = f"({format_stamp_ns(info.start_ns)} to {format_stamp_ns(info.end_ns)})"
    lines = [f"{info.path}: {info.kind}, {info.messages} messages, {seconds:.1f} s {span}", ""]
    width = max([len(t.topic) for t in info.topics] + [5])
    type_width = max([len(t.msgtype) for t in info.topics] + [4])
    lines.append(f"  {'topic':<{width}}  {'type':<{type_width}}  {'count':>7}  frame")
    for t in info.topics:
        lines.append(f"  {t.topic:<{width}}  {t.msgtype:<{type_width}}  {t.count:>7}  {t.frame}")
    lines.append("")
    lines.append("tf tree: " + ("; ".join(f"{p} -> {c}{' (static)' if s else ''}" for p, c, s in info.tf_edges) or "none"))
    lines.append("")
    lines.append("localizer run --bag would use:")
    lines.append(f"  scans:    {info.scan_topic or '-'}" + (f" (frame {info.laser_frame})" if info.laser_frame else ""))
    lines.append(f"  odometry: {info.odometry or '-'}")
    if laser_pose is not None:
        x, y, yaw = laser_pose
        lines.append(f"  laser:    --laser-pose ({x:.3f} m, {y:.3f} m, {np.degrees(yaw):.1f} deg)")
    elif info.laser_mount is not None:
        (x, y, yaw), upside_down = info.laser_mount
        lines.append(f"  laser:    at ({x:.3f} m, {y:.3f} m, {np.degrees(yaw):.1f} deg) on the robot"
                     + (", upside down (beam order reversed)" if upside_down else ""))  # fmt: skip
    elif info.scan_topic:
        lines.append("  laser:    mount from /tf (moving)")
    lines.append(f"  map:      {', '.join(info.map_topics) + ' (with --map-topic)' if info.map_topics else 'none in the bag: --map FILE'}")
    problems = [p for p in info.problems if not (laser_pose is not None and "--laser-pose" in p)]
    for problem in problems:
        lines.append(f"problem: {problem}")
    return "\n".join(lines)


def print_info(path: Path, args: argparse.Namespace) -> int:
    """Print the report for ``path`` with the flags of ``args``; 2 if a run would stop."""
    info = inspect_bag(path, scan_topic=args.scan_topic, odom_topic=args.odom_topic, odom_frame=args.odom_frame,
                       base_frame=args.base_frame)  # fmt: skip
    print(format_info(info, args.laser_pose))
    problems = [p for p in info.problems if not (args.laser_pose is not None and "--laser-pose" in p)]
    return 2 if problems else 0


def run(args: argparse.Namespace) -> int:
    if not args.bag.exists():
        raise LocalizerError(f"{args.bag}: no such bag")
    return print_info(args.bag, args)
