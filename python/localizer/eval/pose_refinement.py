"""Scan poses refined to the ones the beam mixture finds most likely: the calibration's pose polish.

A filter's estimate is off by a few centimetres and a fraction of a degree, and that error widens
the residuals a calibration fits (a sigma_hit of 5 cm comes out at 7 to 8 cm at the estimates
of a default run). Each scan's pose is moved to a local maximum of its log-likelihood under a fitted
beam mixture (:class:`~localizer.eval.calibration.BeamMixture`, ranges cast by exact ray marching)
by a compass search: try a step either way along x, y and the heading, take the best if it
improves, else halve the steps; every scan is searched at once, one batched ray cast per step.
With three pose values fitted per scan of K beams, the fit's residual variance shrinks by about
3 / K (under 2% for 180 beams).
"""

from __future__ import annotations

import numpy as np

from localizer.core.casters import make_caster
from localizer.core.grid_map import Map
from localizer.core.se2 import laser_poses, wrap_angle
from localizer.eval.calibration import BeamMixture
from localizer.eval.calibration_samples import METHOD

#: The compass's first steps (metres, radians) and the steps it stops below.
STEP_XY, STEP_THETA = 0.05, np.deg2rad(0.5)
MIN_STEP_XY, MIN_STEP_THETA = 0.0005, np.deg2rad(0.005)
MAX_STEPS = 60


def scan_log_likelihoods(mixture: BeamMixture, measured: np.ndarray, expected: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Log-likelihood of each scan, summed over its beams with a reading: shape ``measured.shape[:-1]``."""
    z = np.where(valid, np.minimum(measured, mixture.max_range), 0.0)
    density = np.tensordot(mixture.weights, mixture.components(z, np.minimum(expected, mixture.max_range)), axes=1)
    return np.where(valid, np.log(np.maximum(density, 1e-300)), 0.0).sum(axis=-1)


def refine_poses(
    map: Map,
    poses: np.ndarray,
    ranges: np.ndarray,
    angles: np.ndarray,
    laser_pose: np.ndarray,
    mixture: BeamMixture,
    range_min: float = 0.0,
) -> np.ndarray:
    """Each scan's pose moved to a local maximum of its likelihood under ``mixture``.

    Parameters
    ----------
    map : Map
    poses : array_like, shape (S, 3)
        Robot-centre poses of the scans (the start), metres and radians.
    ranges : array_like, shape (S, K)
        Readings, metres (NaN: no reading).
    angles : array_like, shape (K,)
        Beam angles relative to the laser heading, radians.
    laser_pose : array_like, shape (3,)
        The laser's mount on the robot.
    mixture : BeamMixture
        The beam model the poses are fitted under (its ``max_range`` caps the rays).
    range_min : float
        Readings below it are no readings, metres.

    Returns
    -------
    ndarray, shape (S, 3)
        The refined poses; a pose is never less likely than its start.
    """
    poses = np.array(poses, dtype=float).reshape(-1, 3)
    ranges = np.asarray(ranges, dtype=float)
    angles = np.ascontiguousarray(angles, dtype=float)
    valid = np.isfinite(ranges) & (ranges >= range_min)
    caster = make_caster(map.grid, METHOD, mixture.max_range)
    directions = np.vstack([np.eye(3), -np.eye(3)])  # (6, 3): +-x, +-y, +-theta

    def likelihoods(candidates: np.ndarray, rows: np.ndarray) -> np.ndarray:  # candidates (R, C, 3) of scans rows (R,) -> (R, C)
        flat = candidates.reshape(-1, 3)
        cast = caster.calc_range_repeat_angles(np.ascontiguousarray(laser_poses(flat, laser_pose)), angles)
        shape = candidates.shape[:2] + (len(angles),)
        return scan_log_likelihoods(mixture, np.broadcast_to(ranges[rows, None, :], shape),
                                    cast.reshape(shape).astype(float), np.broadcast_to(valid[rows, None, :], shape))  # fmt: skip

    steps = np.tile([STEP_XY, STEP_XY, STEP_THETA], (len(poses), 1))
    current = likelihoods(poses[:, None, :], np.arange(len(poses)))[:, 0]
    for _ in range(MAX_STEPS):
        active = (steps[:, 0] >= MIN_STEP_XY) | (steps[:, 2] >= MIN_STEP_THETA)
        if not active.any():
            break
        index = np.flatnonzero(active)
        candidates = poses[index, None, :] + directions[None, :, :] * steps[index, None, :]
        values = likelihoods(candidates, index)
        best = np.argmax(values, axis=1)
        gain = values[np.arange(len(index)), best] > current[index] + 1e-9
        moved, stuck = index[gain], index[~gain]
        poses[moved] = candidates[gain, best[gain]]
        current[moved] = values[gain, best[gain]]
        steps[stuck] /= 2.0
    poses[:, 2] = wrap_angle(poses[:, 2])
    return poses
