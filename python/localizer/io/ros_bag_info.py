"""What a bag holds, and what :class:`~localizer.io.ros_bag.BagReader` would read from it.

For ``localizer bag-info`` and ``localizer run --bag PATH --list``: topics, types and message
counts (from the bag's index), each stamped topic's ``frame_id`` (its first message), the tf tree
(all of ``/tf_static`` and the first :data:`TF_SAMPLE` messages of ``/tf``), and the choices of a
run: scan topic, odometry, laser mount, map topics; or why a run would fail.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from localizer.errors import LocalizerError
from localizer.io.ros_bag import (
    bag_errors,
    bag_kind,
    choose_topic,
    open_bag,
    topics_of_type,
)
from localizer.io.ros_messages import (
    GRID_TYPE,
    ODOMETRY_TYPE,
    SCAN_TYPE,
    TF_TYPE,
    stamp_ns,
)
from localizer.io.ros_tf import TransformBuffer, laser_mount

#: How many ``/tf`` messages are read to find the dynamic frames.
TF_SAMPLE = 200


@dataclass
class TopicInfo:
    """One topic: its type, message count and the frame its first message names (or "")."""

    topic: str
    msgtype: str
    count: int
    frame: str = ""


@dataclass
class BagInfo:
    """A bag's contents and a run's choices (``None`` and a reason in ``problems`` where a run
    would stop). Stamps are integer nanoseconds (bag time)."""

    path: Path
    kind: str
    start_ns: int
    end_ns: int
    messages: int
    topics: list[TopicInfo]
    tf_edges: list[tuple[str, str, bool]]
    scan_topic: str | None = None
    odometry: str | None = None
    laser_frame: str | None = None
    laser_mount: tuple[np.ndarray, bool] | None = None
    map_topics: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def _first_frame(reader: Any, connection: Any) -> str:
    for _, _, raw in reader.messages(connections=[connection]):
        msg = reader.deserialize(raw, connection.msgtype)
        header = getattr(msg, "header", None)
        return str(header.frame_id) if header is not None else ""
    return ""


def inspect_bag(path: str | Path, *, scan_topic: str | None = None, odom_topic: str | None = None,
                odom_frame: str = "odom", base_frame: str | None = None) -> BagInfo:  # fmt: skip
    """Read a bag's index, its first messages and its tf tree; see the module's description."""
    path = Path(path)
    ros, storage = bag_kind(path)
    reader = open_bag(path)
    try:
        with bag_errors(path):
            return _inspect(reader, path, f"ROS {ros} ({storage})", scan_topic, odom_topic, odom_frame, base_frame)
    finally:
        reader.close()


def _inspect(reader: Any, path: Path, kind: str, scan_topic: str | None, odom_topic: str | None,
             odom_frame: str, base_frame: str | None) -> BagInfo:  # fmt: skip
    topics: dict[str, TopicInfo] = {}
    for c in reader.connections:
        info = topics.setdefault(c.topic, TopicInfo(c.topic, c.msgtype, 0))
        info.count += c.msgcount
        if not info.frame and c.msgtype != TF_TYPE and c.msgcount:
            info.frame = _first_frame(reader, c)
    tf = TransformBuffer(str(path))
    for name, limit in (("/tf_static", None), ("/tf", TF_SAMPLE)):
        connections = [c for c in reader.connections if c.topic == name and c.msgtype == TF_TYPE]
        for n, (c, _, raw) in enumerate(reader.messages(connections=connections) if connections else []):
            if limit is not None and n >= limit:
                break
            for t in reader.deserialize(raw, c.msgtype).transforms:
                tr, q = t.transform.translation, t.transform.rotation
                tf.add(t.header.frame_id, t.child_frame_id, stamp_ns(t.header.stamp), (tr.x, tr.y, tr.z),
                       (q.x, q.y, q.z, q.w), name == "/tf_static", name)  # fmt: skip
    info = BagInfo(path, kind, reader.start_time if reader.message_count else 0, reader.end_time if reader.message_count else 0,
                   reader.message_count, sorted(topics.values(), key=lambda t: t.topic), tf.frames(),
                   map_topics=topics_of_type(reader, GRID_TYPE))  # fmt: skip

    def attempt(call: Any) -> Any:
        try:
            return call()
        except LocalizerError as error:
            info.problems.append(str(error))
            return None

    info.scan_topic = attempt(lambda: choose_topic(reader, SCAN_TYPE, scan_topic, "--scan-topic", path))
    has_tf = "/tf" in topics and topics["/tf"].msgtype == TF_TYPE
    base = (base_frame or "base_link").lstrip("/")
    if odom_topic is not None or (not has_tf and topics_of_type(reader, ODOMETRY_TYPE)):
        info.odometry = attempt(lambda: choose_topic(reader, ODOMETRY_TYPE, odom_topic, "--odom-topic", path))
        if info.odometry and base_frame is None:
            base = _child_frame(reader, info.odometry) or base
    elif has_tf:
        if tf.chain(odom_frame, base) is None:
            info.problems.append(f"{path}: no /tf chain from '{odom_frame}' to '{base}' (see the frames; "
                                 "--odom-frame, --base-frame or --odom-topic)")  # fmt: skip
        else:
            info.odometry = f"/tf {odom_frame} -> {base}"
    else:
        info.problems.append(f"{path}: no /tf and no nav_msgs/Odometry topic: no odometry in the bag")
    if info.scan_topic is not None:
        info.laser_frame = topics[info.scan_topic].frame.lstrip("/")
        chain = tf.chain(base, info.laser_frame)
        if chain is None:
            info.problems.append(f"{path}: no transform from '{base}' to the laser frame '{info.laser_frame}' "
                                 "in /tf_static or /tf: a run needs --laser-pose X Y YAW")  # fmt: skip
        elif tf.is_static(chain):
            info.laser_mount = attempt(lambda: _mount(tf.lookup(base, info.laser_frame, 0), path, info.laser_frame))
    return info


def _child_frame(reader: Any, topic: str) -> str:
    for c in reader.connections:
        if c.topic == topic:
            for _, _, raw in reader.messages(connections=[c]):
                return str(reader.deserialize(raw, c.msgtype).child_frame_id).lstrip("/")
    return ""


def _mount(matrix: np.ndarray | None, path: Path, frame: str | None) -> tuple[np.ndarray, bool]:
    if matrix is None:
        raise LocalizerError(f"{path}: laser frame '{frame}': no transform")
    try:
        return laser_mount(matrix)
    except ValueError as error:
        raise LocalizerError(f"{path}: laser frame '{frame}': {error}") from None
