"""Pose estimates from a weighted particle set.

- "mean": weighted mean of x and y, circular mean of the heading, and the 3x3 covariance about
  it, heading differences wrapped.
- "cluster": the same of the heaviest cluster, clusters being connected buckets of an
  (x, y, theta) grid (:func:`cluster_labels`), as ROS AMCL clusters the leaves of its kd-tree.
  On a multi-modal cloud its mean is one of the modes, not a point between them.

Both are C++ (``rangelib``); the filter asks its ``FilterCore`` for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import rangelib
from localizer.core.params import Params, failed, param
from localizer.errors import LocalizerError

ESTIMATORS = ("mean", "cluster")


@dataclass(frozen=True)
class EstimateParams(Params):
    """The pose estimate, and the clusters it (and KLD-sampling, and the kept modes) bucket by."""

    section = "estimate"

    estimator: str = param("cluster", f"pose estimate, one of {list(ESTIMATORS)}")
    cluster_xy: float = param(0.5, "cluster bucket size in x and y, metres (AMCL's kd-tree: 0.5)")
    cluster_theta: float = param(float(np.deg2rad(10.0)), "cluster bucket size in heading, radians (AMCL's: 10 deg)")

    def problems(self) -> list[str]:
        return failed(
            (self.estimator in ESTIMATORS, f"estimator must be one of {list(ESTIMATORS)}"),
            (self.cluster_xy > 0 and self.cluster_theta > 0, "cluster_xy and cluster_theta must be > 0"),
        )

    @property
    def cells(self) -> tuple[float, float]:
        """(cluster_xy m, cluster_theta rad), the bucket of :func:`cluster_labels`."""
        return self.cluster_xy, self.cluster_theta


@dataclass(frozen=True)
class Estimate:
    """A pose estimate.

    Attributes
    ----------
    pose : ndarray, shape (3,)
        ``(x, y, theta)``, metres and radians, heading in ``[-pi, pi)``.
    covariance : ndarray, shape (3, 3)
        Weighted covariance of the particles the estimate is made of (m^2, m rad, rad^2).
    weight : float
        Share of the total weight in those particles (1 for "mean").
    clusters : int
        Number of clusters in the cloud (1 for "mean").
    """

    pose: np.ndarray
    covariance: np.ndarray
    weight: float = 1.0
    clusters: int = 1


def cluster_labels(particles: np.ndarray, cell_xy: float, cell_theta: float) -> np.ndarray:
    """Cluster index of each particle (N, 3) -> (N,) int, clusters numbered from 0.

    Particles are put in buckets of ``cell_xy`` metres by ``cell_xy`` by ``cell_theta`` radians
    (``floor(2 pi / cell_theta)`` heading bins over ``[-pi, pi)``); two buckets are in one
    cluster when they are neighbours (26-connectivity, the heading axis wrapping around at
    +-pi), directly or through other occupied buckets (``rangelib.cluster_labels``).
    """
    return rangelib.cluster_labels(np.asarray(particles, dtype=float), cell_xy, cell_theta, threads=1)


def estimate_pose(
    particles: np.ndarray,
    weights: np.ndarray,
    method: str = "cluster",
    cell_xy: float = 0.5,
    cell_theta: float = np.deg2rad(10.0),
) -> Estimate:
    """Estimate the pose from particles (N, 3) with weights (N,) (any positive scale).

    The pose is the weighted mean of x and y and the circular mean of the heading
    ``atan2(sum w sin(theta), sum w cos(theta))``; the covariance is the weighted one about it,
    heading differences wrapped (``rangelib.estimate_pose``, as ``FilterCore.estimate``).

    Parameters
    ----------
    method : {"mean", "cluster"}
        "mean": of all particles; "cluster": of the heaviest cluster (:func:`cluster_labels`),
        the same as "mean" on a single-mode cloud.
    cell_xy, cell_theta : float
        Bucket size of the clustering, metres and radians (AMCL's kd-tree: 0.5 m, 10 degrees).
    """
    check_estimator(method)
    return Estimate(*rangelib.estimate_pose(np.asarray(particles, dtype=float), np.asarray(weights, dtype=float),
                                            method == "cluster", cell_xy=cell_xy, cell_theta=cell_theta, threads=1))


def check_estimator(method: str) -> None:
    """Raise LocalizerError unless ``method`` is one of :data:`ESTIMATORS`."""
    if method not in ESTIMATORS:
        raise LocalizerError(f"unknown estimator {method!r}; choose one of {ESTIMATORS}")
