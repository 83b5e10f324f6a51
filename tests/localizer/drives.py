"""Small synthetic worlds for replay and command-line tests: a room with furniture and a drive,
and two rooms that look alike.

Scans are exact Bresenham ranges from the true poses, so a correct filter tracks the drive closely.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rangelib

from localizer.core.grid_map import Map
from localizer.core.se2 import compose, laser_poses, relative
from localizer.io.cmu_log import CMU_LASER, write_cmu_log
from localizer.io.records import Odometry

RESOLUTION = 0.05


def room_map() -> Map:
    """A 12 x 8 m room with walls and asymmetric furniture, 5 cm cells, origin (-1, -1, 0)."""
    occupied = np.zeros((160, 240), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    occupied[30:50, 40:70] = True  # a table
    occupied[100:160, 120:125] = True  # a partition from the top wall
    occupied[60:70, 180:230] = True  # a shelf
    return Map.from_occupancy(occupied, RESOLUTION, (-1.0, -1.0, 0.0))


ROOM = 80  # cells: 4 m wide rooms, the second 4.05 m to the right of the first
TWIN = (ROOM + 1) * RESOLUTION  # how far the second room is from the first
PILLAR = (slice(10, 16), slice(ROOM + 2 + 45, ROOM + 2 + 50))  # in the second room, right of its centre


def two_rooms(pillar: bool) -> Map:
    """Two closed 4 x 3 m rooms side by side, each with the same asymmetric furniture (no rotation
    or mirror maps a room onto itself); with ``pillar``, the second room also has a pillar."""
    occupied = np.zeros((62, 2 * ROOM + 3), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, ROOM + 1, -1]] = True
    for left in (1, ROOM + 2):
        occupied[1:15, left + 5 : left + 25] = True  # a desk along the bottom wall, left of centre
        occupied[40:61, left + 60 : left + 64] = True  # a partition from the top wall, right of centre
    occupied[PILLAR] = pillar
    return Map.from_occupancy(occupied, RESOLUTION, (0.0, 0.0, 0.0))


def true_drive(scans: int = 40) -> np.ndarray:
    """True robot poses (scans, 3): 10 stationary scans, then forward 6 cm a scan with a slow turn."""
    poses = [np.array([1.5, 3.0, 0.1])]
    for k in range(1, scans):
        step = np.zeros(3) if k < 10 else np.array([0.06, 0.0, 0.01])
        poses.append(compose(poses[-1], step))
    return np.array(poses)


def drive_records(map: Map, poses: np.ndarray, odom_start: np.ndarray = np.array([10.0, -4.0, 1.0])) -> list:
    """Odometry and scan records of a drive; odometry in its own frame (rigidly moved from the map frame)."""
    caster = rangelib.Bresenham(map.grid, CMU_LASER.max_range)
    # Odometry = map poses seen from another frame: compose(odom_start, relative(poses[0], p)).
    records: list = []
    for k, pose in enumerate(poses):
        odom = compose(odom_start, relative(poses[0], pose))
        t = 0.1 * k
        records.append(Odometry(stamp=t, pose=odom))
        laser = laser_poses(pose, CMU_LASER.offset)
        ranges = caster.calc_range_repeat_angles(laser[None, :], CMU_LASER.angles())[0].astype(float)
        records.append(CMU_LASER.scan(t + 0.05, ranges, odom))
    return records


def write_drive(path: Path, scans: int = 40) -> tuple[Map, np.ndarray]:
    """Write the drive's log to ``path``; returns the map and the true poses."""
    map = room_map()
    poses = true_drive(scans)
    write_cmu_log(path, drive_records(map, poses))
    return map, poses
