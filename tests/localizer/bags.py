"""Small hand-made bags for the ROS bag tests: a tf chain, a laser mount and scans."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from localizer.io.bag_writer import BagWriter
from localizer.io.ros_messages import SCAN_TYPE, TF_TYPE

T0 = 1_700_000_000_000_000_001


def write_scan_bag(path: Path, ranges: list[float], *, angle_min: float, increment: float, range_min: float,
                   range_max: float, roll: float = 0.0, ros: int = 2) -> Path:  # fmt: skip
    """A bag with one odometry chain, a laser mount and one scan of the given readings."""
    t0 = T0
    with BagWriter(path, ros) as bag:
        m = bag.messages
        for topic, msgtype in (("/tf_static", TF_TYPE), ("/tf", TF_TYPE), ("/scan", SCAN_TYPE)):
            bag.add_topic(topic, msgtype)
        bag.write("/tf_static", t0, m.tf([m.transform(t0, "base_link", "laser", np.array([0.1, 0.0, 0.5]), roll=roll)]))
        for k, pose in enumerate([(0.0, 0.0, 0.0), (1.0, 2.0, 0.4)]):
            stamp = t0 + k * 100_000_000
            bag.write("/tf", stamp, m.tf([m.transform(stamp, "odom", "base_link", np.array(pose))]))
            if k == 0:
                scan = m.laser_scan(stamp + 25_000_000, "laser", np.array(ranges), angle_min, increment, range_min, range_max)
                bag.write("/scan", stamp + 25_000_000, scan)
    return path


def write_custom_bag(path: Path, ros: int = 2, *, scan_topics: tuple[str, ...] = ("/scan",), scan_offsets_ms: tuple[int, ...] = (25, 75),
                     mount: bool = True, tf: bool = True, empty_map: bool = False) -> Path:  # fmt: skip
    """A bag of odometry on /tf (0 to 100 ms), a mount on /tf_static (unless not ``mount``), and
    3-beam scans at ``scan_offsets_ms`` on each of ``scan_topics``; with ``empty_map``, a /map
    topic without a message."""
    with BagWriter(path, ros) as bag:
        m = bag.messages
        bag.add_topic("/tf_static", TF_TYPE)
        if tf:
            bag.add_topic("/tf", TF_TYPE)
        for topic in scan_topics:
            bag.add_topic(topic, SCAN_TYPE)
        if empty_map:
            bag.add_topic("/map", "nav_msgs/msg/OccupancyGrid")
        laser = m.transform(T0, "base_link", "laser" if mount else "base_link_other", np.array([0.1, 0.0, 0.0]))
        bag.write("/tf_static", T0, m.tf([laser]))
        # Scans are recorded in bag-time order; their header stamps are the offsets as given.
        events = [(0, 0, "tf"), (100, 100, "tf")] if tf else []
        events += [(bag_ms, ms, topic) for topic in scan_topics for bag_ms, ms in zip(sorted(scan_offsets_ms), scan_offsets_ms)]
        for bag_ms, ms, what in sorted(events, key=lambda e: e[0]):
            stamp, bag_time = T0 + ms * 1_000_000, T0 + bag_ms * 1_000_000
            if what == "tf":
                bag.write("/tf", bag_time, m.tf([m.transform(stamp, "odom", "base_link", np.array([ms / 1000, 0.0, 0.0]))]))
            else:
                bag.write(what, bag_time, m.laser_scan(stamp, "laser", np.ones(3), -0.1, 0.1, 0.0, 10.0))
    return path
