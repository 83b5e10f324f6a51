"""SE(2) geometry: angle wrapping, pose composition and increments, where a scan's beams land.

Poses are ``(x, y, theta)`` in metres and radians (REP 103). ``compose(a, delta)`` moves pose
``a`` by an increment expressed in its own frame; ``relative(a, b)`` is the increment from ``a``
to ``b``, so ``compose(a, relative(a, b)) == b`` (Probabilistic Robotics section 5.4 uses odometry
this way). A laser mounted at ``offset`` on a robot at ``pose`` sits at ``compose(pose, offset)``.
"""

from __future__ import annotations

import numpy as np


def wrap_angle(theta: np.ndarray | float) -> np.ndarray:
    """Angles (radians, any shape) wrapped into ``[-pi, pi)``."""
    return (np.asarray(theta) + np.pi) % (2.0 * np.pi) - np.pi


def compose(poses: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Pose composition ``poses (+) delta``: move each pose by an increment in its own frame.

    Parameters
    ----------
    poses : array_like, shape (N, 3) or (3,)
        ``(x, y, theta)``, metres and radians, world frame.
    delta : array_like, shape (3,) or (N, 3)
        Increment ``(dx, dy, dtheta)`` in the frame of each pose (one for all, or one per pose).

    Returns
    -------
    ndarray, shape of the broadcast of ``poses`` and ``delta``
        New poses. The heading is ``theta + dtheta``, not wrapped (so the composition is exact).
    """
    poses = np.asarray(poses, dtype=float)
    delta = np.asarray(delta, dtype=float)
    theta = poses[..., 2]
    c, s = np.cos(theta), np.sin(theta)
    return np.stack(
        [
            poses[..., 0] + c * delta[..., 0] - s * delta[..., 1],
            poses[..., 1] + s * delta[..., 0] + c * delta[..., 1],
            theta + delta[..., 2],
        ],
        axis=-1,
    )


def relative(pose_a: np.ndarray, pose_b: np.ndarray) -> np.ndarray:
    """The increment ``delta`` with ``pose_a (+) delta == pose_b``, i.e. pose_b in pose_a's frame.

    Parameters
    ----------
    pose_a, pose_b : array_like, shape (3,) or (N, 3)
        ``(x, y, theta)``, metres and radians.

    Returns
    -------
    ndarray, shape (3,) or (N, 3)
        ``(dx, dy, dtheta)`` in the frame of ``pose_a``; ``dtheta`` wrapped into ``[-pi, pi)``.
    """
    a = np.asarray(pose_a, dtype=float)
    b = np.asarray(pose_b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap_angle(b[..., 2] - a[..., 2])], axis=-1)


def laser_poses(poses: np.ndarray, offset: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """World poses of the laser mounted at ``offset`` on robots at ``poses``.

    Parameters
    ----------
    poses : array_like, shape (N, 3) or (3,)
        Robot poses ``(x, y, theta)``, metres and radians.
    offset : array_like, shape (3,)
        Laser pose in the robot frame, metres and radians.

    Returns
    -------
    ndarray, same shape as ``poses``
    """
    return compose(poses, np.asarray(offset, dtype=float))


def scan_endpoints(
    pose: np.ndarray,
    ranges: np.ndarray,
    angles: np.ndarray,
    offset: tuple[float, float, float] | np.ndarray,
    max_range: float,
) -> np.ndarray:
    """World points hit by the beams of one scan taken at robot pose ``pose``.

    Parameters
    ----------
    pose : array_like, shape (3,)
        Robot pose, metres and radians.
    ranges : array_like, shape (K,)
        Readings, metres.
    angles : array_like, shape (K,)
        Beam angles relative to the laser heading, radians.
    offset : array_like, shape (3,)
        Laser pose in the robot frame.
    max_range : float
        Readings at or beyond it hit nothing and are left out, metres.

    Returns
    -------
    ndarray, shape (M, 2)
        ``(x, y)`` of the M beams that hit something, metres.
    """
    ranges = np.asarray(ranges, dtype=float)
    angles = np.asarray(angles, dtype=float)
    hit = np.isfinite(ranges) & (ranges < max_range)
    x, y, theta = laser_poses(np.asarray(pose, dtype=float), offset)
    beam = theta + angles[hit]
    return np.column_stack([x + ranges[hit] * np.cos(beam), y + ranges[hit] * np.sin(beam)])
