"""ROS 1 ``.bag`` files and ROS 2 bag directories (sqlite3 or MCAP), read as a record stream.

No ROS install is needed: ``rosbags`` reads the files and deserializes the messages with the
definitions the bag carries. :class:`BagReader` streams the bag in its recorded order and yields
:class:`~localizer.io.records.Odometry` and :class:`~localizer.io.records.Scan` records with
exact integer-nanosecond stamps (the messages' header stamps):

- scans: ``sensor_msgs/LaserScan`` on one topic, read as :func:`~localizer.io.ros_messages.scan_geometry`
  says (REP 117);
- odometry: the ``/tf`` chain odom -> base_link (tf2-style interpolation,
  :mod:`localizer.io.ros_tf`), or ``nav_msgs/Odometry`` messages on a topic, interpolated to each
  scan's header stamp. A scan waits (at most :data:`TF_WAIT_NS` of later scans) for odometry at
  or after its stamp; scans before the odometry starts or after it ends are dropped and counted
  in :attr:`BagReader.dropped`, as AMCL's tf message filter drops them;
- the laser's mount: base_link -> the scan's ``frame_id`` from ``/tf_static`` (or ``/tf``), any
  x, y, yaw, upside down (roll = pi) too; or given.

Scans, odometry and the chosen tf edges must not go back in time (a LocalizerError says where).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from localizer.core.grid_map import Map
from localizer.core.se2 import wrap_angle
from localizer.errors import LocalizerError
from localizer.io.records import Odometry, Record, Scan
from localizer.io.ros_messages import (
    GRID_TYPE,
    ODOMETRY_TYPE,
    SCAN_TYPE,
    TF_TYPE,
    grid_to_map,
    pose_se2,
    scan_geometry,
    stamp_ns,
)
from localizer.io.ros_tf import TransformBuffer, laser_mount
from localizer.io.trajectory import format_stamp_ns

#: How long a scan waits for its odometry and transforms, in header time of the later scans.
TF_WAIT_NS = 2_000_000_000


def bag_kind(path: str | Path) -> tuple[int, str]:
    """(ROS generation 1 or 2, storage "rosbag1" / "sqlite3" / "mcap") of a bag path."""
    path = Path(path)
    if path.suffix == ".bag":
        return 1, "rosbag1"
    folder = path if path.is_dir() else path.parent
    return 2, "mcap" if any(folder.glob("*.mcap")) else "sqlite3"


@contextmanager
def bag_errors(path: Path, what: str = "") -> Iterator[None]:
    """Turn whatever ``rosbags`` raises on a bad file into a one-line LocalizerError."""
    try:
        yield
    except LocalizerError:
        raise
    except Exception as error:  # noqa: BLE001 - rosbags raises many kinds on truncated or corrupt input
        detail = " ".join(str(error).split()) or type(error).__name__
        raise LocalizerError(f"{path}: truncated or corrupt bag{what}: {detail[:300]}") from None


def open_bag(path: str | Path) -> Any:
    """An opened ``rosbags`` AnyReader of a ROS 1 ``.bag`` or a ROS 2 bag (its directory, or a
    ``.db3`` / ``.mcap`` / ``metadata.yaml`` inside one); close it when done."""
    from rosbags.highlevel import AnyReader

    path = Path(path)
    if not path.exists():
        raise LocalizerError(f"{path}: no such bag")
    if path.is_file() and path.suffix != ".bag":
        path = path.parent
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise LocalizerError(f"{path}: not a ROS 2 bag (no metadata.yaml) nor a ROS 1 .bag file")
    with bag_errors(path):
        reader = AnyReader([path])
        reader.open()
    return reader


def topics_of_type(reader: Any, msgtype: str) -> list[str]:
    """The bag's topics of a message type, sorted."""
    return sorted({c.topic for c in reader.connections if c.msgtype == msgtype})


def choose_topic(reader: Any, msgtype: str, wanted: str | None, flag: str, path: Path) -> str:
    """The topic to read: ``wanted`` (checked), else the bag's only topic of ``msgtype``."""
    found = topics_of_type(reader, msgtype)
    name = msgtype.replace("/msg/", "/")
    if wanted is not None:
        if wanted not in found:
            others = ", ".join(found) or "none"
            raise LocalizerError(f"{path}: {flag} {wanted}: no {name} topic of that name (the bag's: {others})")
        return wanted
    if not found:
        raise LocalizerError(f"{path}: no {name} topic in the bag")
    if len(found) > 1:
        raise LocalizerError(f"{path}: several {name} topics ({', '.join(found)}): choose one with {flag}")
    return found[0]


def read_map_topic(path: str | Path, topic: str) -> Map:
    """The first ``nav_msgs/OccupancyGrid`` message on ``topic`` as a :class:`Map`."""
    path = Path(path)
    reader = open_bag(path)
    try:
        topic = choose_topic(reader, GRID_TYPE, topic, "--map-topic", path)
        connections = [c for c in reader.connections if c.topic == topic]
        with bag_errors(path, f" (reading {topic})"):
            for connection, _, raw in reader.messages(connections=connections):
                msg = reader.deserialize(raw, connection.msgtype)
                try:
                    return grid_to_map(msg)
                except ValueError as error:
                    raise LocalizerError(f"{path}: {topic}: bad occupancy grid: {error}") from None
        raise LocalizerError(f"{path}: map topic {topic} has no message")
    finally:
        reader.close()


class BagReader:
    """Streaming iterator over a bag's records (see the module's description).

    Parameters
    ----------
    path : path
        A ROS 1 ``.bag`` file or a ROS 2 bag directory.
    scan_topic : str, optional
        The ``sensor_msgs/LaserScan`` topic; default the bag's only one.
    odom_topic : str, optional
        Read odometry from this ``nav_msgs/Odometry`` topic instead of ``/tf``. Without it and
        without ``/tf`` in the bag, the bag's only Odometry topic.
    odom_frame, base_frame : str
        The tf chain of the odometry; ``base_frame`` is also where the laser is mounted (default
        ``base_link``, or the odometry messages' ``child_frame_id``).
    laser_pose : array_like, shape (3,), optional
        The laser's mount ``(x, y, yaw)`` on the robot, instead of the bag's transforms.

    Attributes
    ----------
    ros, storage
        The bag's kind (:func:`bag_kind`).
    dropped : dict
        Scans dropped because no odometry covers their stamp: ``before`` / ``after`` it.
    laser_frame : str or None
        The scans' frame (after the first scan).
    """

    def __init__(self, path: str | Path, *, scan_topic: str | None = None, odom_topic: str | None = None,
                 odom_frame: str = "odom", base_frame: str | None = None, laser_pose: Any = None) -> None:  # fmt: skip
        self.path = Path(path)
        self.ros, self.storage = bag_kind(self.path)
        self.reader = open_bag(self.path)
        try:
            self.scan_topic = choose_topic(self.reader, SCAN_TYPE, scan_topic, "--scan-topic", self.path)
            has_tf = "/tf" in {c.topic for c in self.reader.connections if c.msgtype == TF_TYPE}
            if odom_topic is None and not has_tf and topics_of_type(self.reader, ODOMETRY_TYPE):
                odom_topic = choose_topic(self.reader, ODOMETRY_TYPE, None, "--odom-topic", self.path)
            elif odom_topic is not None:
                odom_topic = choose_topic(self.reader, ODOMETRY_TYPE, odom_topic, "--odom-topic", self.path)
            elif not has_tf:
                raise LocalizerError(f"{self.path}: no /tf and no nav_msgs/Odometry topic: no odometry in the bag")
        except BaseException:
            self.reader.close()
            raise
        self.odom_topic = odom_topic
        self.odom_frame = odom_frame.lstrip("/")
        self.base_frame = (base_frame or "base_link").lstrip("/")
        self._base_given = base_frame is not None
        self.laser_pose = None if laser_pose is None else np.asarray(laser_pose, dtype=float).reshape(3)
        self.laser_frame: str | None = None
        self.dropped = {"before": 0, "after": 0}
        self.scans = 0
        self.tf = TransformBuffer(str(self.path))
        self._odom: deque[tuple[int, np.ndarray]] = deque()  # odometry topic samples (ns, pose)
        self._odom_out: deque[int] = deque()  # stamps of odometry records not yet yielded
        self._mounts: dict[str, tuple[np.ndarray, bool]] = {}

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.reader.close()

    def __iter__(self) -> Iterator[Record]:
        return self._records()

    def _where(self, topic: str, ns: int) -> str:
        return f"{self.path}:{topic}@{format_stamp_ns(ns)}"

    def _connections(self, *topics: str) -> list[Any]:
        return [c for c in self.reader.connections if c.topic in topics and (c.topic != "/tf" or c.msgtype == TF_TYPE)]

    def _records(self) -> Iterator[Record]:
        reader = self.reader
        static = [c for c in self._connections("/tf_static") if c.msgtype == TF_TYPE]
        with bag_errors(self.path, " (reading /tf_static)"):
            # (An empty connection list would mean every topic to rosbags.)
            for connection, _, raw in reader.messages(connections=static) if static else ():
                self._add_tf(reader.deserialize(raw, connection.msgtype), static=True)
        topics = [self.scan_topic, self.odom_topic or "/tf"]
        if self.laser_pose is None:
            topics.append("/tf")
        pending: deque[tuple[int, Any]] = deque()
        last: dict[str, int] = {}
        with bag_errors(self.path):
            for connection, _, raw in reader.messages(connections=self._connections(*topics)):
                msg = reader.deserialize(raw, connection.msgtype)
                topic = connection.topic
                if topic == "/tf" and connection.msgtype == TF_TYPE:
                    self._add_tf(msg, static=False)
                    continue
                ns = stamp_ns(msg.header.stamp)
                if ns < last.get(topic, ns):
                    raise LocalizerError(
                        f"{self._where(topic, ns)}: header stamp goes back in time (after {format_stamp_ns(last[topic])})"
                    )
                last[topic] = ns
                if topic == self.scan_topic:
                    pending.append((ns, msg))
                    yield from self._ready(pending, final=False)
                else:
                    self._add_odometry(ns, msg)
                    yield from self._ready(pending, final=False)
        yield from self._ready(pending, final=True)
        yield from self._odometry_records(None)
        if self.scans == 0:
            raise LocalizerError(self._no_scans(last))

    def _no_scans(self, last: dict[str, int]) -> str:
        if self.scan_topic not in last:
            return f"{self.path}: {self.scan_topic} has no message"
        return (f"{self.path}: no scan on {self.scan_topic} falls within the odometry "
                f"({self.dropped['before']} before it starts, {self.dropped['after']} after it ends)")  # fmt: skip

    def _add_tf(self, msg: Any, static: bool) -> None:
        topic = "/tf_static" if static else "/tf"
        for t in msg.transforms:
            ns = stamp_ns(t.header.stamp)
            tr, q = t.transform.translation, t.transform.rotation
            parent, child = t.header.frame_id, t.child_frame_id
            self.tf.add(parent, child, ns, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w), static, topic)
            if not static and self.odom_topic is None and child.lstrip("/") == self.base_frame:
                self._odom_out.append(ns)

    def _add_odometry(self, ns: int, msg: Any) -> None:
        if not self._odom and not self._base_given and msg.child_frame_id:
            self.base_frame = msg.child_frame_id.lstrip("/")
        if not self._odom and msg.header.frame_id:
            self.odom_frame = msg.header.frame_id.lstrip("/")
        if self._odom and ns == self._odom[-1][0]:
            return
        self._odom.append((ns, pose_se2(msg.pose.pose)))
        self._odom_out.append(ns)

    def _odometry_at(self, ns: int) -> tuple[str, np.ndarray | None]:
        """The odometry pose at ``ns``: ("ok", pose (3,)); or "wait" (no odometry at or after
        ``ns`` yet), "before" (the odometry starts after ``ns``), "nochain" (no /tf chain yet)."""
        if self.odom_topic is not None:
            odom = self._odom
            if not odom or odom[-1][0] < ns:
                return "wait", None
            if odom[0][0] > ns:
                return "before", None
            i = next(k for k in range(len(odom)) if odom[k][0] >= ns)
            t1, p1 = odom[i]
            if t1 == ns or i == 0:
                return "ok", p1
            t0, p0 = odom[i - 1]
            u = (ns - t0) / (t1 - t0)
            turn = float(wrap_angle(p1[2] - p0[2]))
            return "ok", np.array([p0[0] + u * (p1[0] - p0[0]), p0[1] + u * (p1[1] - p0[1]), float(wrap_angle(p0[2] + u * turn))])
        chain = self.tf.chain(self.odom_frame, self.base_frame)
        if chain is None:
            return "nochain", None
        later, earlier = self.tf.covers(chain, ns)
        if not later:
            return "wait", None
        if not earlier:
            return "before", None
        pose = self.tf.lookup_pose(self.odom_frame, self.base_frame, ns)
        return ("ok", pose) if pose is not None else ("wait", None)

    def _mount(self, frame: str, ns: int) -> tuple[str, tuple[np.ndarray, bool] | None]:
        """The laser's mount (pose, upside down) in the base frame at ``ns``, or why not."""
        if self.laser_pose is not None:
            return "ok", (self.laser_pose, False)
        if frame in self._mounts:
            return "ok", self._mounts[frame]
        chain = self.tf.chain(self.base_frame, frame)
        if chain is None:
            return "nochain", None
        matrix = self.tf.lookup(self.base_frame, frame, ns)
        if matrix is None:
            return "wait" if not self.tf.covers(chain, ns)[0] else "before", None
        try:
            mount = laser_mount(matrix)
        except ValueError as error:
            raise LocalizerError(f"{self.path}: laser frame '{frame}' on '{self.base_frame}': {error}") from None
        if self.tf.is_static(chain):
            self._mounts[frame] = mount
        return "ok", mount

    def _ready(self, pending: deque[tuple[int, Any]], final: bool) -> Iterator[Record]:
        """Yield the pending scans whose odometry and mount are known (and odometry before them)."""
        while pending:
            ns, msg = pending[0]
            frame = msg.header.frame_id.lstrip("/")
            odom_state, odometry = self._odometry_at(ns)
            mount_state, mount = self._mount(frame, ns)
            if odom_state == "ok" and mount_state == "ok":
                pending.popleft()
                yield from self._odometry_records(ns)
                yield self._scan(ns, msg, frame, odometry, mount)  # type: ignore[arg-type]
                self._forget(ns)
                continue
            waited = final or pending[-1][0] - ns >= TF_WAIT_NS
            if "before" in (odom_state, mount_state):
                pending.popleft()
                self.dropped["before"] += 1
                continue
            if not waited:
                return
            if odom_state == "nochain":
                raise LocalizerError(self._unreachable(self.odom_frame, self.base_frame, ns, "/tf"))
            if mount_state == "nochain":
                raise LocalizerError(
                    self._unreachable(self.base_frame, frame, ns, "/tf_static or /tf") + ": pass --laser-pose X Y YAW"
                )
            pending.popleft()
            self.dropped["after"] += 1

    def _unreachable(self, parent: str, child: str, ns: int, where: str) -> str:
        known = sorted({f for p, c, _ in self.tf.frames() for f in (p, c)})
        return (f"{self._where(self.scan_topic, ns)}: no transform from frame '{parent}' to frame '{child}' in "
                f"{where} (frames in the bag: {', '.join(known) or 'none'})")  # fmt: skip

    def _odometry_records(self, until: int | None) -> Iterator[Record]:
        while self._odom_out and (until is None or self._odom_out[0] <= until):
            ns = self._odom_out.popleft()
            state, pose = self._odometry_at(ns)
            if state == "ok" and pose is not None:
                yield Odometry(ns / 1e9, pose, self._where(self.odom_topic or "/tf", ns), ns)

    def _forget(self, ns: int) -> None:
        """Drop odometry older than what the next records can need (one sample at or before ``ns``)."""
        first = self._odom_out[0] if self._odom_out else ns
        keep = min(ns, first)
        while len(self._odom) > 1 and self._odom[1][0] <= keep:
            self._odom.popleft()
        self.tf.forget_before(keep)

    def _scan(self, ns: int, msg: Any, frame: str, odometry: np.ndarray, mount: tuple[np.ndarray, bool]) -> Scan:
        where = self._where(self.scan_topic, ns)
        range_max, range_min = float(msg.range_max), float(msg.range_min)
        if not (math.isfinite(range_max) and range_max > 0 and math.isfinite(range_min) and range_min < range_max):
            raise LocalizerError(f"{where}: range_min {range_min} / range_max {range_max} are not 0 <= min < max < inf")
        if len(msg.ranges) > 1 and not (math.isfinite(msg.angle_increment) and msg.angle_increment != 0):
            raise LocalizerError(f"{where}: angle_increment {msg.angle_increment} is not a finite nonzero angle")
        pose, upside_down = mount
        ranges, angles = scan_geometry(msg, upside_down)
        self.laser_frame = frame
        self.scans += 1
        return Scan(ns / 1e9, ranges, angles, max(range_min, 0.0), range_max, pose, odometry, where, ns)
