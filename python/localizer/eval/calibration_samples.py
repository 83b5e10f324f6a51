"""What a sensor model is calibrated on: the beams of scans at known poses, and what the map predicts.

For the beam model, each reading and the range cast from its pose by exact ray marching (the
sensor model's ray, capped at its range cap); for the likelihood field, each endpoint's distance
to the nearest obstacle as the model's own field gives it. Beams without a reading (NaN, or below
the laser's ``range_min``) are left out, as the models leave them out.
"""

from __future__ import annotations

import numpy as np

from localizer.core.casters import make_caster
from localizer.core.grid_map import Map
from localizer.core.se2 import laser_poses
from localizer.core.sensors.likelihood_field import LikelihoodFieldModel
from localizer.errors import LocalizerError

#: The exact ray caster the expected ranges come from (the same ranges as Bresenham's).
METHOD = "rm"


def _readings(poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, range_min: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    ranges = np.asarray(ranges, dtype=float)
    angles = np.asarray(angles, dtype=float).reshape(-1)
    if ranges.shape != (len(poses), len(angles)):
        raise LocalizerError(f"scans of shape {ranges.shape} for {len(poses)} poses and {len(angles)} beam angles")
    if not np.all(np.isfinite(poses)):
        raise LocalizerError("calibration poses must be finite")
    valid = np.isfinite(ranges) & (ranges >= range_min) if range_min > 0 else np.isfinite(ranges)
    return poses, ranges, valid


def beam_samples(
    map: Map,
    poses: np.ndarray,
    ranges: np.ndarray,
    angles: np.ndarray,
    laser_pose: np.ndarray,
    max_range: float,
    range_min: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Measured and expected ranges of every beam with a reading.

    Parameters
    ----------
    map : Map
    poses : array_like, shape (S, 3)
        Robot-centre poses of the scans, metres and radians, map frame.
    ranges : array_like, shape (S, K)
        The scans' readings, metres (NaN: no reading).
    angles : array_like, shape (K,)
        Beam angles relative to the laser heading, radians.
    laser_pose : array_like, shape (3,)
        The laser's mount on the robot, metres and radians.
    max_range : float
        The sensor model's range cap, metres.
    range_min : float
        Readings below it are no readings, metres.

    Returns
    -------
    measured, expected : ndarray, shape (N,), float64
        Readings capped at ``max_range``, and the ranges cast from the poses (capped too), metres.
    """
    poses, ranges, valid = _readings(poses, ranges, angles, range_min)
    caster = make_caster(map.grid, METHOD, max_range)
    expected = caster.calc_range_repeat_angles(laser_poses(poses, laser_pose), np.asarray(angles, dtype=float))
    return np.minimum(ranges[valid], max_range), np.minimum(expected[valid].astype(float), max_range)


def endpoint_distances(
    model: LikelihoodFieldModel,
    poses: np.ndarray,
    ranges: np.ndarray,
    angles: np.ndarray,
    laser_pose: np.ndarray,
    range_min: float = 0.0,
) -> np.ndarray:
    """Distance of each endpoint to the nearest obstacle, as ``model`` scores it.

    Parameters are those of :func:`beam_samples`; readings at or beyond ``model.max_range`` are
    left out (the model skips them).

    Returns
    -------
    ndarray, shape (N,), float64
        Metres, capped at the model's ``max_dist``; off the map: ``max_dist``.
    """
    poses, ranges, valid = _readings(poses, ranges, angles, range_min)
    valid &= ranges < model.max_range
    laser = laser_poses(poses, laser_pose)
    heading = laser[:, 2:3] + np.asarray(angles, dtype=float)[None, :]
    safe = np.where(valid, ranges, 0.0)
    points = np.stack([laser[:, 0:1] + safe * np.cos(heading), laser[:, 1:2] + safe * np.sin(heading)], axis=-1)
    return np.asarray(model.field.distance(np.ascontiguousarray(points[valid])), dtype=float)
