"""The record stream every reader yields: odometry poses, laser scans and landmark observations, in time order.

A reader (a CMU log, a simulation, a ROS bag) knows its robot, so each :class:`Scan` carries
its own geometry: beam angles, ``range_min`` / ``range_max`` and the laser's mount pose on the
robot, besides its readings and the robot's odometry pose at its stamp. The replay consumes any
iterable of :data:`Record` and never opens a file. Units: metres, radians, seconds (REP 103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

import numpy as np

from localizer.core.params import Params, param


@dataclass(frozen=True)
class Odometry:
    """An odometry pose.

    Attributes
    ----------
    stamp : float
        Time, seconds.
    pose : ndarray, shape (3,)
        Odometry pose ``(x, y, theta)`` of the robot centre, metres and radians, in the odometry
        frame (only increments between poses mean anything in the map).
    source : str
        Where the record came from, for messages (``file:line``); empty if made in memory.
    stamp_ns : int or None
        The exact time, integer nanoseconds (ROS bags: the header stamp, epoch time); ``stamp``
        is then ``stamp_ns / 1e9``, which a float64 keeps only to ~0.2 us at 1.7e9 s. ``None``
        for readers whose times are plain seconds (CMU logs).
    """

    stamp: float
    pose: np.ndarray
    source: str = ""
    stamp_ns: int | None = None


@dataclass(frozen=True)
class Scan:
    """A laser scan with its geometry.

    Attributes
    ----------
    stamp : float
        Time, seconds.
    ranges : ndarray, shape (K,)
        Readings, metres, in beam order; NaN = no reading; ``>= range_max`` = nothing hit.
    angles : ndarray, shape (K,)
        Beam angles relative to the laser heading, radians (counter-clockwise).
    range_min, range_max : float
        The laser's limits, metres: readings below ``range_min`` are no readings, readings at or
        beyond ``range_max`` hit nothing.
    laser_pose : ndarray, shape (3,)
        The laser's mount pose in the robot frame, metres and radians.
    odometry : ndarray, shape (3,)
        The robot's odometry pose at ``stamp`` (see :class:`Odometry`).
    source : str
        Where the record came from, for messages (``file:line``, ``BAG:/scan@STAMP``).
    stamp_ns : int or None
        The exact time, integer nanoseconds, or ``None`` (see :class:`Odometry`).
    """

    stamp: float
    ranges: np.ndarray
    angles: np.ndarray
    range_min: float
    range_max: float
    laser_pose: np.ndarray
    odometry: np.ndarray
    source: str = ""
    stamp_ns: int | None = None


@dataclass(frozen=True)
class LandmarkObservation:
    """Range-bearing observations of landmarks at one instant (:mod:`localizer.core.landmarks`).

    Attributes
    ----------
    stamp : float
        Time, seconds.
    odometry : ndarray, shape (3,)
        The robot's odometry pose at ``stamp`` (see :class:`Odometry`).
    ids : ndarray, shape (M,), int64
        The landmark of each observation (an id of the landmark map), -1 when not known.
    ranges : ndarray, shape (M,)
        Distances from the sensor to the landmarks, metres.
    bearings : ndarray, shape (M,)
        Directions of the landmarks relative to the sensor heading, radians (counter-clockwise).
    sensor_pose : ndarray, shape (3,)
        The sensor's mount pose in the robot frame, metres and radians (the robot centre: zeros).
    source : str
        Where the record came from, for messages (``file:line``).
    stamp_ns : int or None
        The exact time, integer nanoseconds, or ``None`` (see :class:`Odometry`).
    """

    stamp: float
    odometry: np.ndarray
    ids: np.ndarray
    ranges: np.ndarray
    bearings: np.ndarray
    sensor_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    source: str = ""
    stamp_ns: int | None = None


Record = Union[Odometry, Scan, LandmarkObservation]


@dataclass(frozen=True)
class LaserLayout(Params):
    """The laser of a log that does not describe it (a CMU log): evenly spread beams.

    The ``beams`` readings of a scan are spread counter-clockwise over ``fov``, the first at
    ``-fov / 2`` and one every ``fov / beams`` (so the CMU laser's 180 beams run from -90 to +89
    degrees). The defaults are the CMU Wean Hall robot's SICK laser: 25 cm ahead of the robot
    centre, saturating at 8183 cm (robotdata2 also reports 8187-8191 cm for nothing hit:
    readings at or above ``max_range`` are saturated).
    """

    section = "laser"

    beams: int = param(180, "readings per scan")
    fov: float = param(math.pi, "field of view, radians; beam k at -fov/2 + k fov/beams")
    offset: tuple[float, float, float] = param((0.25, 0.0, 0.0), "mount pose (x, y, theta) on the robot, metres and radians")
    max_range: float = param(81.83, "saturation: readings at or above it hit nothing, metres")

    def problems(self) -> list[str]:
        ok = self.beams >= 1 and self.fov > 0 and self.max_range > 0 and len(self.offset) == 3
        return [] if ok else ["beams must be >= 1, fov and max_range > 0, offset (x, y, theta)"]

    def angles(self) -> np.ndarray:
        """Beam angles relative to the laser heading, shape (beams,), radians."""
        return -self.fov / 2 + (self.fov / self.beams) * np.arange(self.beams)

    def scan(self, stamp: float, ranges: np.ndarray, odometry: np.ndarray, source: str = "") -> Scan:
        """A :class:`Scan` of this laser (range_min 0)."""
        return Scan(
            stamp, np.asarray(ranges, dtype=float), self.angles(), 0.0, float(self.max_range),
            np.asarray(self.offset, dtype=float), np.asarray(odometry, dtype=float), source,
        )  # fmt: skip
