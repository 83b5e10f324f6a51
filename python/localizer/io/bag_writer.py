"""Writing ROS bags without ROS: a simulated drive, and a localization result to replay in RViz.

A :class:`BagWriter` writes ROS 1 ``.bag`` files or ROS 2 bag directories (sqlite3 ``.db3`` or
MCAP storage) with ``rosbags``, message by message (nothing is held back but the current chunk).
:func:`write_drive_bag` writes a simulated run as a robot would record it (``/scan``, ``/odom``,
``/tf`` odom -> base_link, ``/tf_static`` base_link -> laser, ``/map``); :class:`ResultBag`
writes what AMCL publishes (``/amcl_pose``, ``/particlecloud``, ``/tf`` map -> odom).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from localizer.core.grid_map import Map
from localizer.core.se2 import compose, relative
from localizer.errors import LocalizerError
from localizer.io.ros_messages import (
    GRID_TYPE,
    ODOMETRY_TYPE,
    POSE_ARRAY_TYPE,
    POSE_COV_TYPE,
    SCAN_TYPE,
    TF_TYPE,
    Messages,
)  # fmt: skip
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

STORAGES = ("sqlite3", "mcap")
_NEVER = QosTime(sec=2147483647, nsec=4294967295)
#: ROS 2 QoS of latched topics (/tf_static, /map): transient local, as tf2 and map_server offer.
LATCHED_QOS = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  _NEVER, _NEVER, QosLiveliness.AUTOMATIC, _NEVER, False)  # fmt: skip


def result_bag_path(out_dir: Path, ros: int) -> Path:
    """Where ``--out-bag`` writes: ``DIR/result.bag`` (ROS 1) or the directory ``DIR/result/``."""
    return out_dir / ("result.bag" if ros == 1 else "result")


class BagWriter:
    """A bag being written; use as a context manager.

    Parameters
    ----------
    path : path
        ROS 1: the ``.bag`` file; ROS 2: the bag directory. An existing bag there is replaced.
    ros : {1, 2}
    storage : {"sqlite3", "mcap"}
        ROS 2 storage plugin.
    """

    def __init__(self, path: str | Path, ros: int, storage: str = "sqlite3") -> None:
        self.path = Path(path)
        self.ros = ros
        if storage not in STORAGES:
            raise LocalizerError(f"unknown ROS 2 storage {storage!r}; choose one of {', '.join(STORAGES)}")
        self.messages = Messages(ros)
        self._remove_old()
        if ros == 1:
            from rosbags.rosbag1 import Writer as Writer1

            self._writer: Any = Writer1(self.path)
        else:
            from rosbags.rosbag2 import StoragePlugin
            from rosbags.rosbag2 import Writer as Writer2

            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            self._writer = Writer2(self.path, version=Writer2.VERSION_LATEST, storage_plugin=plugin)
        self._connections: dict[str, Any] = {}

    def _remove_old(self) -> None:
        if self.path.is_file() and self.path.suffix == ".bag":
            self.path.unlink()
        elif self.path.is_dir() and (self.path / "metadata.yaml").is_file():
            shutil.rmtree(self.path)
        elif self.path.exists():
            raise LocalizerError(f"{self.path}: exists and is not a bag; not overwriting it")

    def __enter__(self) -> BagWriter:
        self._writer.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self._writer.close()

    def add_topic(self, topic: str, msgtype: str, latched: bool = False) -> None:
        """Declare a topic (its type; latched = ROS 1 latching / ROS 2 transient-local QoS)."""
        store = self.messages.typestore
        if self.ros == 1:
            connection = self._writer.add_connection(topic, msgtype, typestore=store, latching=1 if latched else 0)
        else:
            qos = [LATCHED_QOS] if latched else []
            connection = self._writer.add_connection(topic, msgtype, typestore=store, offered_qos_profiles=qos)
        self._connections[topic] = connection

    def write(self, topic: str, stamp_ns: int, msg: Any) -> None:
        """Write a message with bag time ``stamp_ns`` (integer nanoseconds)."""
        self._writer.write(self._connections[topic], int(stamp_ns), self.messages.serialize(msg))


def write_drive_bag(
    path: str | Path,
    ros: int,
    *,
    stamps_ns: np.ndarray,
    is_scan: np.ndarray,
    odometry: np.ndarray,
    ranges: np.ndarray,
    angle_min: float,
    angle_increment: float,
    range_max: float,
    laser_pose: np.ndarray,
    upside_down: bool = False,
    map: Map | None = None,
    storage: str = "sqlite3",
    scan_rate: float = 10.0,
) -> None:
    """Write a recorded (simulated) drive as a bag.

    Topics: ``/tf_static`` (base_link -> laser, once, latched), ``/map`` (the map, once,
    latched), then at each odometry event ``/odom`` (``nav_msgs/Odometry``, odom -> base_link)
    and ``/tf`` (the same transform), and at each scan ``/scan`` (``sensor_msgs/LaserScan`` in
    frame ``laser``; readings at ``range_max`` written as ``+inf``, REP 117's no return).

    Parameters
    ----------
    stamps_ns : ndarray, shape (M,), int64
        Event times, integer nanoseconds.
    is_scan : ndarray, shape (M,), bool
    odometry : ndarray, shape (M, 3)
        Odometry pose at each event, metres and radians.
    ranges : ndarray, shape (S, K)
        Scans, metres, in increasing beam angle in the robot's plane.
    angle_min, angle_increment : float
        The beams' angles in the robot's plane: ``angle_min + k * angle_increment``, radians.
    range_max : float
        Metres.
    laser_pose : ndarray, shape (3,)
        Mount ``(x, y, yaw)`` on the robot.
    upside_down : bool
        Mount the laser with roll = pi: the messages then hold the beams in reverse order, from
        ``-(angle_min + (K-1) increment)`` upwards, as that laser reports them.
    map : Map, optional
        Written on ``/map``.
    """
    beams = ranges.shape[1] if ranges.ndim == 2 else 0
    if upside_down:
        angle_min = -(angle_min + (beams - 1) * angle_increment)
    stamps = [int(v) for v in np.asarray(stamps_ns).reshape(-1)]
    with BagWriter(path, ros, storage) as bag:
        m = bag.messages
        bag.add_topic("/tf_static", TF_TYPE, latched=True)
        bag.add_topic("/tf", TF_TYPE)
        bag.add_topic("/odom", ODOMETRY_TYPE)
        bag.add_topic("/scan", SCAN_TYPE)
        start = stamps[0] if stamps else 0
        mount = m.transform(start, "base_link", "laser", laser_pose, roll=np.pi if upside_down else 0.0)
        bag.write("/tf_static", start, m.tf([mount]))
        if map is not None:
            bag.add_topic("/map", GRID_TYPE, latched=True)
            bag.write("/map", start, m.occupancy_grid(start, "map", map))
        scan = 0
        for stamp, scan_event, pose in zip(stamps, is_scan, odometry):
            if scan_event:
                z = np.where(ranges[scan] >= range_max, np.inf, ranges[scan])
                if upside_down:
                    z = z[::-1]
                msg = m.laser_scan(stamp, "laser", z, angle_min, angle_increment, 0.0, range_max, 1.0 / scan_rate)
                bag.write("/scan", stamp, msg)
                scan += 1
            else:
                bag.write("/odom", stamp, m.odometry(stamp, "odom", "base_link", pose))
                bag.write("/tf", stamp, m.tf([m.transform(stamp, "odom", "base_link", pose)]))


class ResultBag(BagWriter):
    """A localization result as AMCL publishes it.

    ``/amcl_pose`` (``geometry_msgs/PoseWithCovarianceStamped``, the estimate's cluster
    covariance) and ``/particlecloud`` (``geometry_msgs/PoseArray``, at most
    :attr:`MAX_PARTICLES` poses evenly picked from the cloud) after each filter update, and
    ``/tf`` map -> odom at every scan, stamped with the scan's stamp.

    Parameters
    ----------
    path, ros, storage
        As :class:`BagWriter`.
    map_frame, odom_frame : str
        The frames of the published transform (AMCL's ``global_frame_id`` and ``odom_frame_id``).
    """

    MAX_PARTICLES = 1000

    def __init__(self, path: str | Path, ros: int, storage: str = "sqlite3", *, map_frame: str = "map",
                 odom_frame: str = "odom") -> None:  # fmt: skip
        super().__init__(path, ros, storage)
        self.map_frame, self.odom_frame = map_frame, odom_frame

    def __enter__(self) -> ResultBag:
        super().__enter__()
        self.add_topic("/amcl_pose", POSE_COV_TYPE)
        self.add_topic("/particlecloud", POSE_ARRAY_TYPE)
        self.add_topic("/tf", TF_TYPE)
        return self

    def scan(self, stamp_ns: int, pose: np.ndarray, odometry: np.ndarray) -> None:
        """At a scan: ``/tf`` map -> odom, ``pose`` (map) composed with the inverse of ``odometry``."""
        map_to_odom = compose(np.asarray(pose, dtype=float), relative(np.asarray(odometry, dtype=float), np.zeros(3)))
        m = self.messages
        self.write("/tf", stamp_ns, m.tf([m.transform(stamp_ns, self.map_frame, self.odom_frame, map_to_odom)]))

    def update(self, stamp_ns: int, pose: np.ndarray, covariance: np.ndarray, particles: np.ndarray) -> None:
        """After a filter update: ``/amcl_pose`` and ``/particlecloud`` (particles (N, 3), map frame)."""
        m = self.messages
        self.write("/amcl_pose", stamp_ns, m.pose_with_covariance(stamp_ns, self.map_frame, pose, covariance))
        index = np.unique(np.round(np.linspace(0, len(particles) - 1, min(len(particles), self.MAX_PARTICLES))).astype(int))
        self.write("/particlecloud", stamp_ns, m.pose_array(stamp_ns, self.map_frame, np.asarray(particles)[index]))
