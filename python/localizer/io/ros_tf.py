"""A transform buffer for recorded ``/tf`` and ``/tf_static`` (tf2's model, without ROS).

Frames form a tree: each child frame has one parent and either one static transform or a time
series of dynamic ones. :meth:`TransformBuffer.lookup` composes the edges between two frames at
a time, each dynamic edge interpolated between its two samples around that time (translation
linearly, rotation by slerp), as tf2 does; it never extrapolates. Old samples are dropped with
:meth:`TransformBuffer.forget_before`, so a long recording is buffered in bounded memory.

Transforms are 4 x 4 homogeneous matrices (metres); a transform ``parent <- child`` maps
points of the child frame into the parent frame. Times are integer nanoseconds.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from localizer.errors import LocalizerError
from localizer.io.trajectory import format_stamp_ns


def quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (normalised first; w last, as ROS)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 0 or not math.isfinite(n):
        raise ValueError(f"invalid quaternion ({x}, {y}, {z}, {w})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def transform_matrix(translation: tuple[float, float, float], rotation: tuple[float, float, float, float]) -> np.ndarray:
    """Homogeneous transform (4, 4) from a translation (metres) and a quaternion (x, y, z, w)."""
    matrix = np.eye(4)
    matrix[:3, :3] = quaternion_matrix(*rotation)
    matrix[:3, 3] = translation
    return matrix


def yaw_quaternion(yaw: float, roll: float = 0.0) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation ``Rz(yaw) Rx(roll)``, radians."""
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    return (cy * sr, sy * sr, sy * cr, cy * cr)


def matrix_se2(matrix: np.ndarray) -> np.ndarray:
    """The planar part of a transform: ``(x, y, yaw)`` (3,), metres and radians."""
    return np.array([matrix[0, 3], matrix[1, 3], math.atan2(matrix[1, 0], matrix[0, 0])])


def se2_matrix(pose: np.ndarray) -> np.ndarray:
    """Homogeneous transform (4, 4) of a planar pose ``(x, y, yaw)``."""
    x, y, yaw = (float(v) for v in pose)
    return transform_matrix((x, y, 0.0), yaw_quaternion(yaw))


#: Largest tilt of a laser's scan plane from the base's horizontal plane (either way up), radians.
MAX_LASER_TILT = math.radians(20.0)


def laser_mount(matrix: np.ndarray) -> tuple[np.ndarray, bool]:
    """A laser's mount in the base frame, as the planar filter sees it.

    Parameters
    ----------
    matrix : ndarray, shape (4, 4)
        The transform base <- laser.

    Returns
    -------
    pose : ndarray, shape (3,)
        ``(x, y, yaw)`` of the laser on the robot, metres and radians: yaw is the heading of the
        laser's x axis projected on the base plane.
    upside_down : bool
        Whether the laser's z axis points down (mounted upside down, roll = pi): a beam at angle
        ``a`` in the laser frame then points at ``yaw - a`` in the base frame, so the beam angles
        change sign and their order reverses (AMCL's convention).

    Raises
    ------
    ValueError
        If the scan plane is tilted by more than :data:`MAX_LASER_TILT`.
    """
    up = float(matrix[2, 2])
    if abs(up) < math.cos(MAX_LASER_TILT):
        raise ValueError(f"its scan plane is tilted {math.degrees(math.acos(max(-1.0, min(1.0, abs(up))))):.0f} deg from the base's")
    return np.array([matrix[0, 3], matrix[1, 3], math.atan2(matrix[1, 0], matrix[0, 0])]), up < 0


def _slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (4,) at ``u`` in [0, 1] (the shorter way)."""
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    angle = math.acos(dot)
    return (math.sin((1 - u) * angle) * q0 + math.sin(u * angle) * q1) / math.sin(angle)


@dataclass
class _Edge:
    """One child frame's link to its parent: static (one transform) or a series of samples."""

    parent: str
    static: np.ndarray | None = None
    stamps: deque[int] = field(default_factory=deque)
    samples: deque[tuple[np.ndarray, np.ndarray]] = field(default_factory=deque)  # (translation (3,), quaternion (4,))

    planar: bool = True  # every transform a rotation about z only (the 2D fast path applies)
    static_se2: tuple[float, float, float] | None = None

    def at(self, stamp_ns: int) -> np.ndarray | None:
        """The transform parent <- child at ``stamp_ns``, or None outside the samples."""
        if self.static is not None:
            return self.static
        if not self.stamps or not self.stamps[0] <= stamp_ns <= self.stamps[-1]:
            return None
        i = bisect_left(self.stamps, stamp_ns)
        t1, q1 = self.samples[i]
        if self.stamps[i] == stamp_ns or i == 0:
            return transform_matrix(tuple(t1), tuple(q1))
        t0, q0 = self.samples[i - 1]
        u = (stamp_ns - self.stamps[i - 1]) / (self.stamps[i] - self.stamps[i - 1])
        return transform_matrix(tuple(t0 + u * (t1 - t0)), tuple(_slerp(q0, q1, u)))

    def se2_at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The planar transform ``(x, y, yaw)`` at ``stamp_ns`` (for planar edges; the same
        interpolation as :meth:`at`: slerp about z is linear in yaw the shorter way)."""
        if self.static_se2 is not None:
            return self.static_se2
        stamps = self.stamps
        if not stamps or not stamps[0] <= stamp_ns <= stamps[-1]:
            return None
        i = bisect_left(stamps, stamp_ns)
        t1, q1 = self.samples[i]
        yaw1 = 2.0 * math.atan2(q1[2], q1[3])
        if stamps[i] == stamp_ns or i == 0:
            return (float(t1[0]), float(t1[1]), yaw1)
        t0, q0 = self.samples[i - 1]
        u = (stamp_ns - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        yaw0 = 2.0 * math.atan2(q0[2], q0[3])
        turn = (yaw1 - yaw0 + math.pi) % (2 * math.pi) - math.pi
        return (float(t0[0] + u * (t1[0] - t0[0])), float(t0[1] + u * (t1[1] - t0[1])), yaw0 + u * turn)


#: Largest |qx|, |qy| of a quaternion taken for a rotation about z alone.
PLANAR_TOLERANCE = 1e-9


def _is_planar(rotation: tuple[float, float, float, float]) -> bool:
    return abs(rotation[0]) < PLANAR_TOLERANCE and abs(rotation[1]) < PLANAR_TOLERANCE


def _compose_se2(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def _invert_se2(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


class TransformBuffer:
    """Static and dynamic transforms of a recording, looked up between frames at a time.

    Parameters
    ----------
    source : str
        What the transforms come from (a bag's path), for messages.
    """

    def __init__(self, source: str = "/tf") -> None:
        self.source = source
        self.edges: dict[str, _Edge] = {}
        self._chains: dict[tuple[str, str], list[tuple[str, bool]] | None] = {}  # emptied when the tree changes

    def add(self, parent: str, child: str, stamp_ns: int, translation: tuple[float, float, float],
            rotation: tuple[float, float, float, float], static: bool, topic: str = "/tf") -> None:
        """Record a transform parent <- child (metres; quaternion x, y, z, w).

        Raises
        ------
        LocalizerError
            When a dynamic transform's stamp is earlier than the last one of the same frames.
        """
        parent, child = parent.lstrip("/"), child.lstrip("/")
        edge = self.edges.get(child)
        planar = _is_planar(rotation)  # (z offsets do not move x, y under rotations about z)
        if static:
            self._chains.clear()
            se2 = (float(translation[0]), float(translation[1]), 2.0 * math.atan2(rotation[2], rotation[3]))
            self.edges[child] = _Edge(parent, transform_matrix(translation, rotation), planar=planar,
                                      static_se2=se2 if planar else None)  # fmt: skip
            return
        if edge is None or edge.parent != parent or edge.static is not None:
            self._chains.clear()
            edge = self.edges[child] = _Edge(parent)
        edge.planar = edge.planar and planar
        if edge.stamps and stamp_ns <= edge.stamps[-1]:
            if stamp_ns == edge.stamps[-1]:
                return  # the same transform again (several publishers or a repeated message)
            raise LocalizerError(
                f"{self.source}: {topic} {parent} -> {child}: stamp {format_stamp_ns(stamp_ns)} goes back in time "
                f"(after {format_stamp_ns(edge.stamps[-1])})"
            )
        edge.stamps.append(stamp_ns)
        edge.samples.append((np.asarray(translation, dtype=float), np.asarray(rotation, dtype=float)))

    def chain(self, target: str, source: str) -> list[tuple[str, bool]] | None:
        """The edges from frame ``source`` up and down to frame ``target``.

        Returns
        -------
        list of (child frame, inverted) or None
            Each edge by its child frame, ``inverted`` for the edges walked from parent to child;
            None when the frames are not connected (yet).
        """
        target, source = target.lstrip("/"), source.lstrip("/")
        key = (target, source)
        if key not in self._chains:
            self._chains[key] = self._find_chain(target, source)
        return self._chains[key]

    def _find_chain(self, target: str, source: str) -> list[tuple[str, bool]] | None:
        up_source = self._ancestors(source)
        up_target = self._ancestors(target)
        common = next((frame for frame in up_source if frame in up_target), None)
        if common is None:
            return None
        path = [(frame, False) for frame in up_source[: up_source.index(common)]]
        return path + [(frame, True) for frame in reversed(up_target[: up_target.index(common)])]

    def _ancestors(self, frame: str) -> list[str]:
        """``frame``, its parent, its grandparent, ... up to the root (loops cut)."""
        seen = [frame]
        while frame in self.edges and self.edges[frame].parent not in seen:
            frame = self.edges[frame].parent
            seen.append(frame)
        return seen

    def covers(self, chain: list[tuple[str, bool]], stamp_ns: int) -> tuple[bool, bool]:
        """(whether every dynamic edge of ``chain`` has samples up to ``stamp_ns``, and whether
        they all start at or before it): both True means :meth:`lookup` can interpolate."""
        later, earlier = True, True
        for child, _ in chain:
            edge = self.edges[child]
            if edge.static is None:
                later = later and bool(edge.stamps) and edge.stamps[-1] >= stamp_ns
                earlier = earlier and bool(edge.stamps) and edge.stamps[0] <= stamp_ns
        return later, earlier

    def lookup(self, target: str, source: str, stamp_ns: int) -> np.ndarray | None:
        """The transform target <- source (4, 4) at ``stamp_ns``; None if unknown at that time."""
        chain = self.chain(target, source)
        if chain is None:
            return None
        # Compose source -> ... -> target: points of `source` mapped into `target`.
        if all(self.edges[child].planar for child, _ in chain):
            pose = self.lookup_se2(chain, stamp_ns)
            return None if pose is None else se2_matrix(np.array(pose))
        result = np.eye(4)
        for child, inverted in chain:
            step = self.edges[child].at(stamp_ns)
            if step is None:
                return None
            if inverted:
                result = np.linalg.inv(step) @ result
            else:
                result = step @ result
        return result

    def lookup_pose(self, target: str, source: str, stamp_ns: int) -> np.ndarray | None:
        """The planar part ``(x, y, yaw)`` (3,) of :meth:`lookup` (fast for planar chains)."""
        chain = self.chain(target, source)
        if chain is not None and all(self.edges[child].planar for child, _ in chain):
            pose = self.lookup_se2(chain, stamp_ns)
            return None if pose is None else np.array([pose[0], pose[1], math.remainder(pose[2], 2 * math.pi)])
        matrix = self.lookup(target, source, stamp_ns)
        return None if matrix is None else matrix_se2(matrix)

    def lookup_se2(self, chain: list[tuple[str, bool]], stamp_ns: int) -> tuple[float, float, float] | None:
        """The planar transform along a chain of planar edges (:meth:`chain`), or None."""
        result = (0.0, 0.0, 0.0)
        for child, inverted in chain:
            step = self.edges[child].se2_at(stamp_ns)
            if step is None:
                return None
            result = _compose_se2(_invert_se2(step), result) if inverted else _compose_se2(step, result)
        return result

    def is_static(self, chain: list[tuple[str, bool]]) -> bool:
        """Whether every edge of ``chain`` is static."""
        return all(self.edges[child].static is not None for child, _ in chain)

    def forget_before(self, stamp_ns: int) -> None:
        """Drop dynamic samples older than ``stamp_ns``, keeping one at or before it per edge."""
        for edge in self.edges.values():
            while len(edge.stamps) > 1 and edge.stamps[1] <= stamp_ns:
                edge.stamps.popleft()
                edge.samples.popleft()

    def frames(self) -> list[tuple[str, str, bool]]:
        """Every edge as (parent, child, static), sorted."""
        return sorted((edge.parent, child, edge.static is not None) for child, edge in self.edges.items())
