"""Where a scan's beams land in the world, seen from a robot pose: laser poses and endpoints."""

from __future__ import annotations

import numpy as np

from localizer.motion_model import compose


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
