"""A simulated range-bearing landmark sensor: noisy observations of the landmarks within range.

Observations are made from the robot centre, of every landmark within ``max_range`` (seen through
walls, like radio beacons or tags above the clutter), with known ids, the exact range plus
``N(0, sigma_r^2)`` and the exact bearing plus ``N(0, sigma_phi^2)`` (wrapped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from localizer.core.landmarks import LandmarkMap
from localizer.core.se2 import wrap_angle
from localizer.errors import LocalizerError


@dataclass(frozen=True)
class LandmarkSensor:
    """What the simulated landmark sensor sees.

    Attributes
    ----------
    max_range : float
        Landmarks farther than this from the robot are not seen, metres.
    sigma_r : float
        Range noise, metres.
    sigma_phi : float
        Bearing noise, radians.
    """

    max_range: float = 10.0
    sigma_r: float = 0.05
    sigma_phi: float = 0.02

    def __post_init__(self) -> None:
        if not (self.max_range > 0 and self.sigma_r >= 0 and self.sigma_phi >= 0):
            raise LocalizerError(f"landmark sensor needs max_range > 0, sigma_r and sigma_phi >= 0, got {self}")

    def observe(
        self, truth: np.ndarray, landmarks: LandmarkMap, rng: np.random.Generator
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Observations from each true pose.

        Parameters
        ----------
        truth : ndarray, shape (S, 3)
            True robot poses, map frame, metres and radians.
        landmarks : LandmarkMap
        rng : numpy Generator

        Returns
        -------
        list of (ids (M,) int64, ranges (M,) m, bearings (M,) rad), one per pose
            The landmarks within range, in the map's order (M may be 0).
        """
        truth = np.asarray(truth, dtype=float).reshape(-1, 3)
        d = landmarks.xy[None, :, :] - truth[:, None, :2]  # (S, L, 2)
        ranges = np.hypot(d[..., 0], d[..., 1])
        bearings = np.arctan2(d[..., 1], d[..., 0]) - truth[:, 2:3]
        noisy_r = np.abs(ranges + self.sigma_r * rng.standard_normal(ranges.shape))  # a range is >= 0
        noisy_phi = wrap_angle(bearings + self.sigma_phi * rng.standard_normal(bearings.shape))
        seen = ranges <= self.max_range
        return [(landmarks.ids[s], noisy_r[k, s], noisy_phi[k, s]) for k, s in enumerate(seen)]

