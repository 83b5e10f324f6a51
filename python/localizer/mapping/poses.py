"""Scans matched to map-frame robot poses by stamp (a localized run's or a simulator's trajectory)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from localizer.core.se2 import wrap_angle
from localizer.errors import LocalizerError
from localizer.io.records import Record, Scan


@dataclass(frozen=True)
class PosedScans:
    """Scans and the map-frame robot pose at each.

    Attributes
    ----------
    scans : list of Scan
    poses : ndarray, shape (S, 3)
        Robot-centre pose at each scan's stamp, map frame, metres and radians.
    total : int
        Scans offered (matched or not, left out by ``start`` or not).
    """

    scans: list[Scan]
    poses: np.ndarray
    total: int

    def __len__(self) -> int:
        return len(self.scans)

    def __add__(self, other: "PosedScans") -> "PosedScans":
        return PosedScans(self.scans + other.scans, np.vstack([self.poses, other.poses]), self.total + other.total)


def poses_at(stamps: np.ndarray, times: np.ndarray, poses: np.ndarray, tolerance: float = 1e-3,
             max_gap: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory's pose at each stamp.

    A stamp within ``tolerance`` of a trajectory stamp takes that pose; one between two
    trajectory stamps at most ``max_gap`` apart takes the pose interpolated between them (linear
    in position, along the shorter turn in heading); any other has none.

    Parameters
    ----------
    stamps : array_like, shape (S,)
        Seconds.
    times : array_like, shape (T,)
        The trajectory's stamps, seconds, increasing.
    poses : array_like, shape (T, 3)
        Its poses, metres and radians.
    tolerance, max_gap : float
        Seconds.

    Returns
    -------
    poses : ndarray, shape (S, 3)
        NaN where there is none.
    found : ndarray, shape (S,), bool
    """
    stamps = np.asarray(stamps, dtype=float).reshape(-1)
    times = np.asarray(times, dtype=float).reshape(-1)
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    out = np.full((len(stamps), 3), np.nan)
    if len(times) == 0:
        return out, np.zeros(len(stamps), dtype=bool)
    if np.any(np.diff(times) <= 0):
        raise LocalizerError("the trajectory's stamps must increase")
    after = np.minimum(np.searchsorted(times, stamps), len(times) - 1)
    before = np.maximum(after - 1, 0)
    nearest = np.where(np.abs(times[after] - stamps) < np.abs(times[before] - stamps), after, before)
    exact = np.abs(times[nearest] - stamps) <= tolerance
    out[exact] = poses[nearest[exact]]
    gap = times[after] - times[before]
    between = ~exact & (times[before] <= stamps) & (stamps <= times[after]) & (gap <= max_gap) & (gap > 0)
    if np.any(between):
        b, a = before[between], after[between]
        w = ((stamps[between] - times[b]) / gap[between])[:, None]
        turn = wrap_angle(poses[a, 2] - poses[b, 2])
        out[between, :2] = (1 - w) * poses[b, :2] + w * poses[a, :2]
        out[between, 2] = wrap_angle(poses[b, 2] + w[:, 0] * turn)
    return out, exact | between


def match_scans(records: Iterable[Record], times: np.ndarray, poses: np.ndarray, *, start: float | None = None,
                tolerance: float = 1e-3, max_gap: float = 0.5, min_share: float = 0.5, source: str = "") -> PosedScans:
    """The scans of a record stream that have a pose in a trajectory (see :func:`poses_at`).

    Parameters
    ----------
    records : iterable of Record
        Any reader's records; odometry records are ignored.
    times, poses : ndarray, shapes (T,) and (T, 3)
        The map-frame trajectory (e.g. :func:`localizer.io.trajectory.read_tum`).
    start : float, optional
        Scans stamped before this (seconds) are left out (e.g. before a filter converged).
    tolerance, max_gap : float
        Seconds, as :func:`poses_at`.
    min_share : float
        Share of the scans (from ``start`` on) that must find a pose.
    source : str
        The trajectory's name, for messages.

    Raises
    ------
    LocalizerError
        When fewer than ``min_share`` of the scans (or none) find a pose.
    """
    scans = [r for r in records if isinstance(r, Scan)]
    total = len(scans)
    if start is not None:
        scans = [s for s in scans if s.stamp >= start]
    stamps = np.array([s.stamp for s in scans], dtype=float)
    found_poses, found = poses_at(stamps, times, poses, tolerance, max_gap)
    if not scans or found.sum() == 0 or found.mean() < min_share:
        span = f"{stamps.min():.3f}..{stamps.max():.3f} s" if len(stamps) else "none"
        tspan = f"{np.min(times):.3f}..{np.max(times):.3f} s" if len(times) else "none"
        raise LocalizerError(
            f"only {int(found.sum())} of {len(scans)} scans (stamps {span}) have a pose in the trajectory "
            f"{source or ''} (stamps {tspan}, {len(times)} poses); is it the trajectory of this log?"
        )
    kept = [s for s, f in zip(scans, found) if f]
    return PosedScans(kept, found_poses[found], total)
