"""How well scans fit the map from the estimated poses: the check of a run without ground truth.

Two measurements over the scans after convergence:

- **beam agreement**: the share of a scan's non-saturated beams whose reading is within
  ``tolerance`` of the range ray cast from the estimated pose (exact ray marching, capped at the
  laser's saturation range);
- **range residual**: the median of ``reading - cast`` over beams within ``residual_window`` of
  their cast range, a systematic offset between the scans and the map (a map whose obstacles are
  drawn thicker than they are makes every reading longer than the cast); the agreement is also
  reported with that offset taken out, which shows how much of the shortfall is the offset;
- **local search**: the pose on a small grid around the estimate (a few centimetres and a fraction
  of a degree apart) that fits the scan best, by the truncated squared range error
  ``mean(min(e^2, tolerance^2))``; its offset from the estimate says whether a clearly better pose
  exists nearby.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rangelib

from localizer.core.grid_map import Map
from localizer.core.se2 import compose
from localizer.core.se2 import laser_poses


@dataclass(frozen=True)
class FitReport:
    """Scan-fit figures of a run.

    Attributes
    ----------
    scans : ndarray, shape (S,), int
        Indices of the scans measured (those after convergence).
    agreement : ndarray, shape (S,)
        Share of each scan's non-saturated beams within the tolerance of the cast range.
    searched : ndarray, shape (L,), int
        Indices of the scans the local search ran on (every ``search_every``-th of ``scans``).
    best_offsets : ndarray, shape (L, 3)
        Offset ``(dx, dy, dtheta)`` of the best grid pose from the estimate, robot frame, m and rad.
    tolerance : float
        Metres.
    median_residual : float
        Median ``reading - cast`` of the beams within the residual window, metres.
    corrected_agreement : ndarray, shape (S,)
        The agreement of each scan once ``median_residual`` is subtracted from the readings.
    corrected_best_offsets : ndarray, shape (L, 3)
        The local search's best offsets on those corrected readings.
    """

    scans: np.ndarray
    agreement: np.ndarray
    searched: np.ndarray
    best_offsets: np.ndarray
    tolerance: float
    median_residual: float = 0.0
    corrected_agreement: np.ndarray | None = None
    corrected_best_offsets: np.ndarray | None = None

    def share_of_scans(self, min_agreement: float = 0.7) -> float:
        """Share of measured scans with at least ``min_agreement`` of their beams agreeing."""
        return float(np.mean(self.agreement >= min_agreement)) if self.agreement.size else 0.0

    @property
    def median_offset_xy(self) -> float:
        """Median distance of the best nearby pose from the estimate, metres."""
        return float(np.median(np.hypot(self.best_offsets[:, 0], self.best_offsets[:, 1])))

    @property
    def corrected_median_offset_xy(self) -> float:
        """:attr:`median_offset_xy` of the search on readings without the median residual, metres."""
        return float(np.median(np.hypot(self.corrected_best_offsets[:, 0], self.corrected_best_offsets[:, 1])))

    @property
    def corrected_median_offset_theta(self) -> float:
        """:attr:`median_offset_theta` of the search on readings without the median residual, radians."""
        return float(np.median(np.abs(self.corrected_best_offsets[:, 2])))

    @property
    def median_offset_theta(self) -> float:
        """Median heading difference of the best nearby pose from the estimate, radians."""
        return float(np.median(np.abs(self.best_offsets[:, 2])))

    def summary(self, min_agreement: float = 0.7) -> dict:
        """The figures as plain JSON types."""
        return {
            "scans_measured": int(self.scans.size),
            "tolerance_m": self.tolerance,
            "median_agreement": float(np.median(self.agreement)) if self.agreement.size else None,
            f"share_of_scans_with_{min_agreement:g}_agreement": self.share_of_scans(min_agreement),
            "median_residual_m": self.median_residual,
            "median_agreement_without_residual": (
                float(np.median(self.corrected_agreement)) if self.corrected_agreement is not None and self.agreement.size else None
            ),
            f"share_of_scans_with_{min_agreement:g}_agreement_without_residual": (
                float(np.mean(self.corrected_agreement >= min_agreement))
                if self.corrected_agreement is not None and self.agreement.size else None
            ),
            "scans_searched": int(self.searched.size),
            "median_best_offset_m": self.median_offset_xy if self.searched.size else None,
            "median_best_offset_deg": float(np.degrees(self.median_offset_theta)) if self.searched.size else None,
            "median_best_offset_without_residual_m": self.corrected_median_offset_xy if self.searched.size else None,
            "median_best_offset_without_residual_deg": (
                float(np.degrees(self.corrected_median_offset_theta)) if self.searched.size else None
            ),
        }


def search_grid(step_xy: float = 0.02, reach_xy: float = 0.1, step_theta: float = np.deg2rad(0.5),
                reach_theta: float = np.deg2rad(2.0)) -> np.ndarray:
    """Offsets ``(dx, dy, dtheta)`` (G, 3) of a regular grid around a pose, robot frame, incl. 0."""
    xy = step_xy * np.arange(-round(reach_xy / step_xy), round(reach_xy / step_xy) + 1)
    theta = step_theta * np.arange(-round(reach_theta / step_theta), round(reach_theta / step_theta) + 1)
    return np.stack(np.meshgrid(xy, xy, theta, indexing="ij"), axis=-1).reshape(-1, 3)


class ScanFit:
    """Scan-fit measurements on a map.

    Parameters
    ----------
    map : Map
    max_range : float
        The laser's saturation range, metres: readings at or above it are left out, rays are cast
        up to it.
    laser_offset : array_like, shape (3,)
        Laser pose in the robot frame.
    tolerance : float
        A beam agrees when its reading is within this of the cast range, metres.
    threads : int
        Ray-casting threads (0 = all cores).
    residual_window : float
        Beams within this of their cast range enter the median residual, metres.
    """

    def __init__(self, map: Map, max_range: float, laser_offset: np.ndarray, tolerance: float = 0.2,
                 threads: int = 0, residual_window: float = 0.5) -> None:
        self.caster = rangelib.RayMarching(map.grid, float(max_range))
        self.max_range = float(max_range)
        self.laser_offset = np.asarray(laser_offset, dtype=float)
        self.tolerance = float(tolerance)
        self.residual_window = float(residual_window)
        self.threads = threads

    def _residuals(self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``reading - cast`` (P, K') of one scan's K' non-saturated beams from robot poses (P, 3),
        and the mask (K,) of those beams."""
        hit = np.isfinite(ranges) & (ranges < self.max_range)
        cast = self.caster.calc_range_repeat_angles(
            np.ascontiguousarray(laser_poses(poses, self.laser_offset)), np.ascontiguousarray(angles[hit]),
            threads=self.threads,
        )
        return ranges[hit][None, :] - cast, hit

    def _around(self, pose: np.ndarray, ranges: np.ndarray, angles: np.ndarray, grid: np.ndarray) -> np.ndarray:
        """``reading - cast`` (G, K') of a scan from the poses ``pose (+) offset``, offsets ``grid`` (G, 3)."""
        candidates = compose(np.asarray(pose, dtype=float)[None, :], grid)
        return self._residuals(candidates, np.asarray(ranges, float), np.asarray(angles, float))[0]

    def _shares(self, residuals: np.ndarray) -> np.ndarray:
        """Share (P,) of each row of ``residuals`` (P, K') within the tolerance; 0 for no beams."""
        if residuals.shape[1] == 0:
            return np.zeros(len(residuals))
        return np.mean(np.abs(residuals) <= self.tolerance, axis=1)

    def agreement(self, pose: np.ndarray, ranges: np.ndarray, angles: np.ndarray) -> float:
        """Share of the scan's non-saturated beams within the tolerance of the range cast from ``pose``.

        Parameters
        ----------
        pose : array_like, shape (3,)
            Robot pose, metres and radians.
        ranges, angles : array_like, shape (K,)
            Readings (metres) and beam angles relative to the laser heading (radians).
        """
        return float(self._shares(self._around(pose, ranges, angles, np.zeros((1, 3))))[0])

    def best_agreement(self, pose: np.ndarray, ranges: np.ndarray, angles: np.ndarray, grid: np.ndarray) -> float:
        """The highest :meth:`agreement` of any pose ``pose (+) offset`` for the offsets ``grid`` (G, 3):
        what the map allows a scan near ``pose``, whatever the estimate."""
        return float(self._shares(self._around(pose, ranges, angles, grid)).max())

    def best_nearby(self, pose: np.ndarray, ranges: np.ndarray, angles: np.ndarray,
                    grid: np.ndarray) -> np.ndarray:
        """Offset (3,) from ``grid`` (G, 3) whose pose fits the scan best (truncated squared error).

        Ties go to the offset nearest to zero, so a flat cost keeps the estimate.
        """
        residuals = self._around(pose, ranges, angles, grid)
        if residuals.shape[1] == 0:
            return np.zeros(3)
        cost = np.minimum(np.abs(residuals), self.tolerance) ** 2
        total = cost.mean(axis=1)
        best = np.flatnonzero(total <= total.min() + 1e-12)
        size = np.hypot(grid[best, 0], grid[best, 1]) + np.abs(grid[best, 2])
        return grid[best[np.argmin(size)]]

    def measure(self, poses: np.ndarray, ranges: np.ndarray, angles: np.ndarray, first: int = 0,
                search_every: int = 10, grid: np.ndarray | None = None) -> FitReport:
        """Fit of scans ``first..S-1`` of a run.

        Parameters
        ----------
        poses : array_like, shape (S, 3)
            Estimated robot pose at each scan.
        ranges : array_like, shape (S, K)
            The scans' readings, metres.
        angles : array_like, shape (K,)
            Beam angles, radians.
        first : int
            First scan measured (e.g. the scan of convergence).
        search_every : int
            Run the local search on every this-many-th measured scan (it casts G rays per beam).
        grid : ndarray, shape (G, 3), optional
            Offsets of the local search; :func:`search_grid` by default.
        """
        grid = search_grid() if grid is None else grid
        poses = np.asarray(poses, dtype=float)
        ranges = np.asarray(ranges, dtype=float)
        angles = np.asarray(angles, dtype=float)
        scans = np.arange(first, len(poses))
        residuals = [self._residuals(poses[i][None, :], ranges[i], angles)[0][0] for i in scans]
        near = np.concatenate([r[np.abs(r) <= self.residual_window] for r in residuals] + [np.empty(0)])
        offset = float(np.median(near)) if near.size else 0.0

        agreement = np.array([self._shares(r[None, :])[0] for r in residuals])
        corrected = np.array([self._shares(r[None, :] - offset)[0] for r in residuals])
        searched = scans[:: max(1, search_every)]
        offsets = np.array([self.best_nearby(poses[i], ranges[i], angles, grid) for i in searched]).reshape(-1, 3)
        corrected_offsets = np.array(
            [self.best_nearby(poses[i], ranges[i] - offset, angles, grid) for i in searched]
        ).reshape(-1, 3)
        return FitReport(scans, agreement, searched, offsets, self.tolerance, offset, corrected, corrected_offsets)
