"""Errors of an estimated trajectory against ground truth (both TUM files, the same map frame).

No alignment: a localizer's output is already in the map frame, and an offset is an error.
Poses are matched by timestamp (nearest within a tolerance). Metrics:

- absolute trajectory error (ATE) of position (RMSE, mean, median, max; metres) and of heading
  (wrapped difference; degrees), over the whole trajectory and after convergence;
- relative pose error (RPE) over ``rpe_distance`` metres of true path: for every matched pose
  ``i`` and the first ``j`` at least that far along the path, the error of the estimated motion
  ``(gt_i^-1 gt_j)^-1 (est_i^-1 est_j)``, translation (m) and rotation (deg);
- time to convergence: the first time after which the position error stays under a threshold
  (0.25 m), in seconds from the first matched pose.

The ATE numbers are those of ``evo_ape tum gt est`` (``--pose_relation trans_part`` and
``angle_deg``); see /work/notes/sim.md for the check.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from localizer.errors import LocalizerError
from localizer.core.se2 import relative, wrap_angle

#: Largest timestamp difference of a matched pair, seconds (evo's default ``max_diff``).
MATCH_TOLERANCE = 0.01
#: Position error under which an estimate counts as converged, metres.
CONVERGENCE_THRESHOLD = 0.25
#: Path length of the relative pose error, metres.
RPE_DISTANCE = 1.0


def associate(gt_times: np.ndarray, est_times: np.ndarray, tolerance: float = MATCH_TOLERANCE) -> tuple[np.ndarray, np.ndarray]:
    """Pair each estimate with the nearest ground-truth time within ``tolerance`` seconds.

    Each ground-truth pose is used at most once (by its closest estimate).

    Returns
    -------
    gt_index, est_index : ndarray, shape (P,), int
        Matched indices, in increasing time.
    """
    gt_times = np.asarray(gt_times, dtype=float)
    est_times = np.asarray(est_times, dtype=float)
    order = np.argsort(gt_times, kind="stable")
    sorted_t = gt_times[order]
    if len(sorted_t) == 0 or len(est_times) == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    right = np.clip(np.searchsorted(sorted_t, est_times), 0, len(sorted_t) - 1)
    left = np.maximum(right - 1, 0)
    nearer = np.where(np.abs(sorted_t[left] - est_times) <= np.abs(sorted_t[right] - est_times), left, right)
    gap = np.abs(sorted_t[nearer] - est_times)
    est_index = np.flatnonzero(gap <= tolerance)
    gt_index = order[nearer[est_index]]
    # Keep the closest estimate of each ground-truth pose.
    best = np.lexsort((gap[est_index], gt_index))
    _, first = np.unique(gt_index[best], return_index=True)
    keep = best[first]
    keep = keep[np.argsort(gt_times[gt_index[keep]], kind="stable")]
    return gt_index[keep], est_index[keep]


def _stats(values: np.ndarray) -> dict[str, float | None]:
    if values.size == 0:
        return {"rmse": None, "mean": None, "median": None, "max": None}
    return {
        "rmse": float(np.sqrt(np.mean(values**2))),
        "mean": float(np.mean(values)),
        "median": float(np.median(values)),
        "max": float(np.max(values)),
    }


@dataclass(frozen=True)
class Evaluation:
    """Matched poses and their errors.

    Attributes
    ----------
    times : ndarray, shape (P,)
        Ground-truth timestamps of the matched pairs, seconds.
    truth, estimate : ndarray, shape (P, 3)
        The matched poses, metres and radians.
    position_error : ndarray, shape (P,)
        Metres.
    heading_error : ndarray, shape (P,)
        Estimate minus truth, wrapped into [-pi, pi), radians.
    unmatched : int
        Estimates with no ground truth within the tolerance.
    convergence_threshold : float
        Metres.
    rpe_distance : float
        Metres.
    """

    times: np.ndarray
    truth: np.ndarray
    estimate: np.ndarray
    position_error: np.ndarray
    heading_error: np.ndarray
    unmatched: int
    convergence_threshold: float = CONVERGENCE_THRESHOLD
    rpe_distance: float = RPE_DISTANCE

    @property
    def converged_index(self) -> int | None:
        """First matched index from which the position error stays under the threshold."""
        above = np.flatnonzero(~(self.position_error < self.convergence_threshold))
        first = int(above[-1] + 1) if above.size else 0
        return first if first < len(self.times) else None

    @property
    def convergence_time(self) -> float | None:
        """Seconds from the first matched pose to convergence, None if never converged."""
        index = self.converged_index
        return None if index is None else float(self.times[index] - self.times[0])

    def relative_errors(self) -> tuple[np.ndarray, np.ndarray]:
        """RPE over ``rpe_distance`` metres of true path: translation (m), rotation (rad), (R,) each."""
        path = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(self.truth[:, :2], axis=0), axis=1))])
        end = np.searchsorted(path, path + self.rpe_distance)
        start = np.flatnonzero(end < len(path))
        end = end[start]
        error = relative(relative(self.truth[start], self.truth[end]), relative(self.estimate[start], self.estimate[end]))
        return np.hypot(error[:, 0], error[:, 1]), np.abs(error[:, 2])

    def metrics(self) -> dict[str, Any]:
        """All figures as plain JSON types (None where undefined)."""
        heading_deg = np.rad2deg(np.abs(self.heading_error))
        index = self.converged_index
        after = slice(index, None) if index is not None else slice(0, 0)
        translation, rotation = self.relative_errors()
        return {
            "matched": int(len(self.times)),
            "unmatched_estimates": int(self.unmatched),
            "ate_position_m": _stats(self.position_error),
            "ate_heading_deg": _stats(heading_deg),
            "convergence": {
                "threshold_m": self.convergence_threshold,
                "converged": index is not None,
                "time_s": self.convergence_time,
                "timestamp": None if index is None else float(self.times[index]),
            },
            "after_convergence": {
                "poses": int(len(self.times[after])),
                "ate_position_m": _stats(self.position_error[after]),
                "ate_heading_deg": _stats(heading_deg[after]),
            },
            "rpe": {
                "distance_m": self.rpe_distance,
                "pairs": int(len(translation)),
                "translation_m": _stats(translation),
                "rotation_deg": _stats(np.rad2deg(rotation)),
            },
        }


def evaluate(
    gt_times: np.ndarray,
    gt_poses: np.ndarray,
    est_times: np.ndarray,
    est_poses: np.ndarray,
    *,
    tolerance: float = MATCH_TOLERANCE,
    convergence_threshold: float = CONVERGENCE_THRESHOLD,
    rpe_distance: float = RPE_DISTANCE,
) -> Evaluation:
    """Match an estimated trajectory to ground truth and compute its errors.

    Parameters
    ----------
    gt_times, est_times : array_like, shape (G,), (E,)
        Seconds.
    gt_poses, est_poses : array_like, shape (G, 3), (E, 3)
        ``(x, y, theta)``, metres and radians, the same frame.
    tolerance : float
        Largest timestamp difference of a matched pair, seconds.
    convergence_threshold : float
        Metres.
    rpe_distance : float
        Metres of true path per relative pose error.

    Raises
    ------
    LocalizerError
        If no pose matches.
    """
    gt_poses = np.asarray(gt_poses, dtype=float).reshape(-1, 3)
    est_poses = np.asarray(est_poses, dtype=float).reshape(-1, 3)
    gi, ei = associate(gt_times, est_times, tolerance)
    if len(gi) == 0:
        raise LocalizerError(f"no estimated pose is within {tolerance} s of a ground-truth pose: different runs?")
    truth, estimate = gt_poses[gi], est_poses[ei]
    return Evaluation(
        times=np.asarray(gt_times, dtype=float)[gi],
        truth=truth,
        estimate=estimate,
        position_error=np.hypot(*(estimate[:, :2] - truth[:, :2]).T),
        heading_error=wrap_angle(estimate[:, 2] - truth[:, 2]),
        unmatched=int(len(est_poses) - len(ei)),
        convergence_threshold=convergence_threshold,
        rpe_distance=rpe_distance,
    )


def format_report(metrics: dict[str, Any]) -> str:
    """A few lines for a terminal from :meth:`Evaluation.metrics`."""

    def figure(value: float | None, unit: str, scale: float = 1.0, digits: int = 3) -> str:
        return "n/a" if value is None else f"{value * scale:.{digits}f} {unit}"

    position, heading = metrics["ate_position_m"], metrics["ate_heading_deg"]
    after = metrics["after_convergence"]
    conv = metrics["convergence"]
    rpe = metrics["rpe"]
    lines = [
        f"matched poses: {metrics['matched']} ({metrics['unmatched_estimates']} estimates unmatched)",
        f"position error: rmse {figure(position['rmse'], 'm')}, mean {figure(position['mean'], 'm')}, "
        f"median {figure(position['median'], 'm')}, max {figure(position['max'], 'm')}",
        f"heading error: rmse {figure(heading['rmse'], 'deg', digits=2)}, max {figure(heading['max'], 'deg', digits=2)}",
        f"converged (error < {conv['threshold_m']} m from then on): "
        + (f"after {conv['time_s']:.2f} s" if conv["converged"] else "never"),
    ]
    if conv["converged"]:
        lines.append(
            f"after convergence: position rmse {figure(after['ate_position_m']['rmse'], 'cm', 100, 1)}, "
            f"max {figure(after['ate_position_m']['max'], 'cm', 100, 1)}; "
            f"heading rmse {figure(after['ate_heading_deg']['rmse'], 'deg', digits=2)}"
        )
    lines.append(
        f"relative error over {rpe['distance_m']} m ({rpe['pairs']} pairs): translation rmse "
        f"{figure(rpe['translation_m']['rmse'], 'cm', 100, 1)}, rotation rmse {figure(rpe['rotation_deg']['rmse'], 'deg', digits=2)}"
    )
    return "\n".join(lines)


def write_metrics(path: str | Path, metrics: dict[str, Any]) -> None:
    """Write the metrics as indented JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(metrics, indent=2) + "\n")
