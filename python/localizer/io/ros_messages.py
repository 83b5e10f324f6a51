"""ROS messages <-> the package's arrays: laser scans (REP 117), occupancy grids, poses, stamps.

Readers get deserialized messages (``rosbags`` dataclasses, ROS 1 and ROS 2 alike); writers get
messages built here from a ``rosbags`` typestore (ROS 1 Noetic or ROS 2 Humble definitions).
Stamps are integer nanoseconds throughout (``sec * 10**9 + nanosec``), never float seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from localizer.core.grid_map import Map
from localizer.io.maps import DEFAULT_FREE_THRESH, DEFAULT_OCCUPIED_THRESH, classify
from localizer.io.ros_tf import yaw_quaternion
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
POSE_COV_TYPE = "geometry_msgs/msg/PoseWithCovarianceStamped"
POSE_ARRAY_TYPE = "geometry_msgs/msg/PoseArray"

# tf2_msgs/TFMessage is not among rosbags' ROS 1 Noetic definitions; its ROS 1 text:
_TF_MSG_ROS1 = "geometry_msgs/TransformStamped[] transforms\n"


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` (ROS 1 ``time``) -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def quaternion_yaw(q: Any) -> float:
    """Yaw (rad) of a ``geometry_msgs/Quaternion`` (ZYX convention; exact for yaw-only ones)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_se2(pose: Any) -> np.ndarray:
    """A ``geometry_msgs/Pose`` -> ``(x, y, yaw)`` (3,), metres and radians."""
    return np.array([pose.position.x, pose.position.y, quaternion_yaw(pose.orientation)])


def scan_geometry(msg: Any, upside_down: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A ``sensor_msgs/LaserScan``'s readings and beam angles, as the filter reads them.

    Beam ``k`` is at ``angle_min + k * angle_increment`` (any field of view, any count, negative
    increments; ``angle_max`` is only checked by the caller). REP 117: ``+inf`` (no return) and
    finite readings above ``range_max`` become ``range_max`` (nothing hit, the beam model's max
    reading); ``-inf`` (too close), NaN (invalid) and finite readings below ``range_min`` become
    NaN (no reading; dropped by the sensor model). An upside-down laser (roll = pi) sees beam
    ``a`` at ``-a`` in the robot's plane. The beams come back in increasing angle.

    Returns
    -------
    ranges : ndarray, shape (K,), float64
        Metres, NaN for no reading.
    angles : ndarray, shape (K,), float64
        Radians from the laser's heading (counter-clockwise, in the base plane), increasing.
    """
    raw = np.asarray(msg.ranges, dtype=np.float64)
    angles = float(msg.angle_min) + float(msg.angle_increment) * np.arange(raw.size)
    range_min, range_max = float(msg.range_min), float(msg.range_max)
    with np.errstate(invalid="ignore"):
        ranges = np.where(raw > range_max, range_max, raw)  # +inf too
        ranges = np.where((raw < range_min) | np.isnan(raw), np.nan, ranges)  # -inf too
    if upside_down:
        angles = -angles
    if raw.size > 1 and angles[1] < angles[0]:
        ranges, angles = ranges[::-1].copy(), angles[::-1].copy()
    return ranges, angles


def grid_to_map(msg: Any, unknown_blocks: bool = True) -> Map:
    """A ``nav_msgs/OccupancyGrid`` -> :class:`Map`.

    ``data`` is row-major from the origin (row ``r`` along +y, as :class:`Map`); a value ``v`` in
    0..100 is the occupancy probability ``v / 100``, classified with map_server's default
    thresholds (occupied above 0.65, free below 0.196); -1 (any negative) is unknown.
    """
    info = msg.info
    width, height = int(info.width), int(info.height)
    data = np.asarray(msg.data, dtype=np.int16).reshape(-1)
    if width < 1 or height < 1 or data.size != width * height:
        raise ValueError(f"{width} x {height} cells but {data.size} values")
    if not float(info.resolution) > 0:
        raise ValueError(f"resolution {info.resolution} is not > 0")
    occupancy = np.where(data < 0, np.nan, np.clip(data, 0, 100) / 100.0).reshape(height, width)
    occupied, free, unknown = classify(occupancy, DEFAULT_OCCUPIED_THRESH, DEFAULT_FREE_THRESH)
    origin = tuple(float(v) for v in pose_se2(info.origin))
    return Map(occupied, free, unknown, float(info.resolution), origin, unknown_blocks)  # type: ignore[arg-type]


class Messages:
    """Builds messages of one ROS generation from a ``rosbags`` typestore.

    Parameters
    ----------
    ros : {1, 2}
        ROS 1 (Noetic definitions, ``seq`` in headers) or ROS 2 (Humble).
    """

    def __init__(self, ros: int) -> None:
        self.ros = ros
        self.typestore: Typestore = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.ROS2_HUMBLE)
        if TF_TYPE not in self.typestore.types:
            from rosbags.typesys import get_types_from_msg

            self.typestore.register(get_types_from_msg(_TF_MSG_ROS1, TF_TYPE))
        self.t = self.typestore.types

    def serialize(self, msg: Any) -> bytes:
        """The message's bytes in the generation's wire format (ROS 1 or CDR)."""
        if self.ros == 1:
            return bytes(self.typestore.serialize_ros1(msg, msg.__msgtype__))
        return bytes(self.typestore.serialize_cdr(msg, msg.__msgtype__))

    def time(self, ns: int) -> Any:
        sec, nanosec = divmod(int(ns), 1_000_000_000)
        return self.t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def header(self, ns: int, frame: str) -> Any:
        if self.ros == 1:
            return self.t["std_msgs/msg/Header"](seq=0, stamp=self.time(ns), frame_id=frame)
        return self.t["std_msgs/msg/Header"](stamp=self.time(ns), frame_id=frame)

    def _quaternion(self, yaw: float, roll: float = 0.0) -> Any:
        x, y, z, w = yaw_quaternion(yaw, roll)
        return self.t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def pose(self, pose: np.ndarray) -> Any:
        """``geometry_msgs/Pose`` of a planar pose ``(x, y, yaw)``."""
        x, y, yaw = (float(v) for v in pose)
        return self.t["geometry_msgs/msg/Pose"](
            position=self.t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=self._quaternion(yaw)
        )

    def transform(self, ns: int, parent: str, child: str, pose: np.ndarray, roll: float = 0.0) -> Any:
        """``geometry_msgs/TransformStamped`` parent <- child of a planar pose (and a roll)."""
        x, y, yaw = (float(v) for v in pose)
        transform = self.t["geometry_msgs/msg/Transform"](
            translation=self.t["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0), rotation=self._quaternion(yaw, roll)
        )
        return self.t["geometry_msgs/msg/TransformStamped"](
            header=self.header(ns, parent), child_frame_id=child, transform=transform
        )

    def tf(self, transforms: list[Any]) -> Any:
        return self.t[TF_TYPE](transforms=transforms)

    def odometry(self, ns: int, frame: str, child: str, pose: np.ndarray) -> Any:
        """``nav_msgs/Odometry`` with the pose (zero covariance and twist)."""
        zero36 = np.zeros(36)
        vector = self.t["geometry_msgs/msg/Vector3"]
        twist = self.t["geometry_msgs/msg/Twist"](linear=vector(x=0.0, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=0.0))
        return self.t[ODOMETRY_TYPE](
            header=self.header(ns, frame),
            child_frame_id=child,
            pose=self.t["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(pose), covariance=zero36),
            twist=self.t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=zero36.copy()),
        )

    def laser_scan(self, ns: int, frame: str, ranges: np.ndarray, angle_min: float, increment: float,
                   range_min: float, range_max: float, scan_time: float = 0.0) -> Any:
        """``sensor_msgs/LaserScan``; ``ranges`` (K,) metres (``+inf`` for no return)."""
        ranges = np.asarray(ranges, dtype=np.float32)
        return self.t[SCAN_TYPE](
            header=self.header(ns, frame), angle_min=float(angle_min),
            angle_max=float(angle_min + increment * (len(ranges) - 1)), angle_increment=float(increment),
            time_increment=0.0, scan_time=float(scan_time), range_min=float(range_min), range_max=float(range_max),
            ranges=ranges, intensities=np.zeros(0, dtype=np.float32),
        )  # fmt: skip

    def occupancy_grid(self, ns: int, frame: str, map: Map) -> Any:
        """``nav_msgs/OccupancyGrid`` of a map: occupied 100, free 0, unknown -1."""
        data = np.where(map.occupied, 100, np.where(map.free, 0, -1)).astype(np.int8).reshape(-1)
        height, width = map.shape
        info = self.t["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(ns), resolution=float(map.resolution), width=width, height=height,
            origin=self.pose(np.asarray(map.origin, dtype=float)),
        )  # fmt: skip
        return self.t[GRID_TYPE](header=self.header(ns, frame), info=info, data=data)

    def pose_with_covariance(self, ns: int, frame: str, pose: np.ndarray, covariance: np.ndarray) -> Any:
        """``geometry_msgs/PoseWithCovarianceStamped``: a planar pose and its (3, 3) covariance
        (x, y, yaw) placed in the 6 x 6 one (x, y, z, roll, pitch, yaw), as AMCL fills it."""
        full = np.zeros((6, 6))
        index = np.array([0, 1, 5])
        full[np.ix_(index, index)] = np.asarray(covariance, dtype=float).reshape(3, 3)
        return self.t[POSE_COV_TYPE](
            header=self.header(ns, frame),
            pose=self.t["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(pose), covariance=full.reshape(-1)),
        )

    def pose_array(self, ns: int, frame: str, poses: np.ndarray) -> Any:
        """``geometry_msgs/PoseArray`` of planar poses (N, 3)."""
        return self.t[POSE_ARRAY_TYPE](header=self.header(ns, frame), poses=[self.pose(p) for p in poses])
