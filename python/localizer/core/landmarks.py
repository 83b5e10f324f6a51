"""Range-bearing landmarks (Probabilistic Robotics section 6.6; Beluga's landmark models).

A measurement ``z = (r, phi)`` of a landmark at ``l = (l_x, l_y)`` from a sensor at
``(x, y, theta)`` (the robot pose composed with the sensor's mount) has the likelihood::

    p(z | x, l) = N(r - r_t; sigma_r) N(wrap(phi - phi_t); sigma_phi)
    r_t = hypot(l_x - x, l_y - y),   phi_t = atan2(l_y - y, l_x - x) - theta

The observations of one instant are independent given the pose: their log-likelihoods add up
(times ``squash``). With known correspondence each observation names its landmark (an id of the
:class:`LandmarkMap`); with unknown correspondence (``correspondence: unknown``, or an id of -1)
each particle associates each observation with the landmark that makes it most likely (nearest
likelihood, PR table 6.5's maximum likelihood correspondence per particle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from localizer.core.params import Params, param
from localizer.core.se2 import compose, wrap_angle
from localizer.errors import LocalizerError

#: The id of an observation whose landmark is not known.
UNKNOWN_ID = -1

CORRESPONDENCES = ("known", "unknown")


@dataclass(frozen=True)
class LandmarkMap:
    """Known landmark positions in the map frame.

    Attributes
    ----------
    ids : ndarray, shape (L,), int64
        Distinct, non-negative identifiers.
    xy : ndarray, shape (L, 2)
        Positions, metres, map frame.
    """

    ids: np.ndarray
    xy: np.ndarray

    def __post_init__(self) -> None:
        ids = np.asarray(self.ids, dtype=np.int64).reshape(-1)
        xy = np.asarray(self.xy, dtype=float).reshape(-1, 2)
        if len(ids) != len(xy) or len(ids) == 0:
            raise LocalizerError(f"a landmark map needs as many ids as positions, at least one ({len(ids)} ids, {len(xy)} positions)")
        unique, counts = np.unique(ids, return_counts=True)
        if (counts > 1).any():
            raise LocalizerError(f"duplicate landmark id(s) {', '.join(str(i) for i in unique[counts > 1])}")
        if (ids < 0).any() or not np.isfinite(xy).all():
            raise LocalizerError("landmark ids must be >= 0 and positions finite")
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "xy", xy)

    def __len__(self) -> int:
        return len(self.ids)

    def index(self, ids: np.ndarray) -> np.ndarray:
        """Row of each id in :attr:`xy`, shape like ``ids``; -1 for :data:`UNKNOWN_ID`.

        Raises
        ------
        LocalizerError
            For an id that is neither a landmark of the map nor -1.
        """
        ids = np.asarray(ids, dtype=np.int64)
        order = np.argsort(self.ids)
        rows = np.searchsorted(self.ids, ids, sorter=order).clip(0, len(self) - 1)
        found = self.ids[order[rows]] == ids
        bad = ~found & (ids != UNKNOWN_ID)
        if bad.any():
            raise LocalizerError(f"landmark id(s) {', '.join(str(i) for i in np.unique(ids[bad]))} not in the landmark map")
        return np.where(found, order[rows], -1)


@dataclass(frozen=True)
class LandmarkParams(Params):
    """Range-bearing landmark model (Probabilistic Robotics 6.6)."""

    section = "landmarks"

    sigma_r: float = param(0.1, "std of a landmark range, metres")
    sigma_phi: float = param(0.05, "std of a landmark bearing, radians")
    correspondence: str = param("known", f"how observations are matched to landmarks, one of {list(CORRESPONDENCES)} (unknown: the most likely landmark per particle)")
    squash: float = param(1.0, "exponent of each observation's likelihood (< 1 tempers correlated observations)")

    def problems(self) -> list[str]:
        ok = self.sigma_r > 0 and self.sigma_phi > 0 and 0 < self.squash <= 1
        problems = [] if ok else ["sigma_r and sigma_phi must be > 0, squash in (0, 1]"]
        if self.correspondence not in CORRESPONDENCES:
            problems.append(f"correspondence must be one of {list(CORRESPONDENCES)}")
        return problems


class LandmarkModel:
    """Log-likelihoods of particles given range-bearing observations of a :class:`LandmarkMap`.

    Parameters
    ----------
    landmarks : LandmarkMap
    params : LandmarkParams
    """

    def __init__(self, landmarks: LandmarkMap, params: LandmarkParams = LandmarkParams()) -> None:
        self.landmarks = landmarks
        self.params = params
        self.squash = params.squash
        # log N(0; sigma) of both factors, once.
        self._norm = -math.log(2.0 * math.pi * params.sigma_r * params.sigma_phi)

    def _log_pdf(self, sensors: np.ndarray, ranges: np.ndarray, bearings: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """log p(z | x, l) of each sensor pose (N, 3) and observation (M,) of landmarks at ``xy`` (M, 2) -> (N, M)."""
        dx = xy[None, :, 0] - sensors[:, 0:1]
        dy = xy[None, :, 1] - sensors[:, 1:2]
        er = (ranges[None, :] - np.hypot(dx, dy)) / self.params.sigma_r
        ephi = wrap_angle(bearings[None, :] - (np.arctan2(dy, dx) - sensors[:, 2:3])) / self.params.sigma_phi
        return self._norm - 0.5 * (er * er + ephi * ephi)

    def log_weights(
        self,
        poses: np.ndarray,
        ranges: np.ndarray,
        bearings: np.ndarray,
        ids: np.ndarray,
        sensor_pose: np.ndarray = np.zeros(3),
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Log-likelihood of the observations for each particle (times ``squash``).

        Parameters
        ----------
        poses : ndarray, shape (N, 3)
            Robot poses, metres and radians, map frame.
        ranges : array_like, shape (M,)
            Distances from the sensor to the landmarks, metres.
        bearings : array_like, shape (M,)
            Directions of the landmarks relative to the sensor heading, radians (counter-clockwise).
        ids : array_like, shape (M,), int
            The landmark each observation is of, or -1 (unknown); ignored when the
            correspondence is ``unknown``.
        sensor_pose : array_like, shape (3,)
            The sensor's mount pose in the robot frame, metres and radians.
        out : ndarray, shape (N,), float64, optional
            Filled and returned.

        Returns
        -------
        ndarray, shape (N,)
            Sum over observations of ``squash * log p(z | x, l)``; 0 for no observation.

        Raises
        ------
        LocalizerError
            For an id not in the landmark map, or arrays of different lengths.
        """
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        ranges = np.asarray(ranges, dtype=float).reshape(-1)
        bearings = np.asarray(bearings, dtype=float).reshape(-1)
        ids = np.asarray(ids, dtype=np.int64).reshape(-1)
        if not len(ranges) == len(bearings) == len(ids):
            raise LocalizerError(f"landmark observation: {len(ranges)} ranges, {len(bearings)} bearings, {len(ids)} ids")
        out = np.zeros(len(poses)) if out is None else out
        out[:] = 0.0
        if len(ranges) == 0:
            return out
        sensors = compose(poses, np.asarray(sensor_pose, dtype=float))
        rows = self.landmarks.index(ids) if self.params.correspondence == "known" else np.full(len(ids), -1)
        known = rows >= 0
        if known.any():
            out += self._log_pdf(sensors, ranges[known], bearings[known], self.landmarks.xy[rows[known]]).sum(axis=1)
        if not known.all():
            out += self.associate(sensors, ranges[~known], bearings[~known]).sum(axis=1)
        out *= self.squash
        return out

    def associate(self, sensors: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> np.ndarray:
        """Nearest-likelihood association: for each sensor pose (N, 3) and observation (M,), the
        largest ``log p(z | x, l)`` over the landmarks -> (N, M).

        One landmark at a time, so memory stays N x M however many landmarks there are.
        """
        best = np.full((len(sensors), len(ranges)), -np.inf)
        for xy in self.landmarks.xy:
            np.maximum(best, self._log_pdf(sensors, ranges, bearings, np.broadcast_to(xy, (len(ranges), 2))), out=best)
        return best

    def nearest(self, poses: np.ndarray, ranges: np.ndarray, bearings: np.ndarray, sensor_pose: np.ndarray = np.zeros(3)) -> np.ndarray:
        """The id of the most likely landmark of each observation (M,) for each pose (N, 3) -> (N, M) int64."""
        sensors = compose(np.asarray(poses, dtype=float).reshape(-1, 3), np.asarray(sensor_pose, dtype=float))
        ranges, bearings = np.asarray(ranges, dtype=float), np.asarray(bearings, dtype=float)
        scores = np.stack([self._log_pdf(sensors, ranges, bearings, np.broadcast_to(xy, (len(ranges), 2))) for xy in self.landmarks.xy])
        return self.landmarks.ids[scores.argmax(axis=0)]
