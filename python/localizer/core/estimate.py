"""Pose estimates from a weighted particle set.

- :func:`weighted_mean`: weighted mean of x and y, circular mean of the heading.
- :func:`weighted_covariance`: 3x3 covariance about a pose, heading differences wrapped.
- :func:`densest_cluster`: the particles of the heaviest cluster, clusters being connected
  buckets of an (x, y, theta) grid, as ROS AMCL clusters the leaves of its kd-tree. On a
  multi-modal cloud its mean is one of the modes, not a point between them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from localizer.core.params import Params, failed, param
from localizer.core.se2 import wrap_angle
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

# One of each pair of opposite offsets of the 26-neighbourhood (the graph is undirected).
_OFFSETS = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), axis=-1).reshape(-1, 3)
_HALF_NEIGHBOURHOOD = _OFFSETS[14:]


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


def weighted_mean(particles: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted mean pose of particles (N, 3) with weights (N,) (any positive scale) -> (3,).

    The heading is the circular mean ``atan2(sum w sin(theta), sum w cos(theta))``.
    """
    # Reductions as sum(w * x): BLAS dot products stall when threads are oversubscribed.
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    x, y = np.sum(w * particles[:, 0]), np.sum(w * particles[:, 1])
    theta = np.arctan2(np.sum(w * np.sin(particles[:, 2])), np.sum(w * np.cos(particles[:, 2])))
    return np.array([x, y, float(wrap_angle(theta))])


def weighted_covariance(particles: np.ndarray, weights: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """Weighted covariance (3, 3) of particles (N, 3) about ``mean`` (3,), heading differences wrapped."""
    w = np.asarray(weights, dtype=float) / np.sum(weights)
    diff = np.ascontiguousarray((particles - mean).T)  # (3, N): one contiguous row per axis
    diff[2] = wrap_angle(diff[2])
    weighted = w * diff
    return np.array([[np.sum(weighted[i] * diff[j]) for j in range(3)] for i in range(3)])


def bucket_indices(values: np.ndarray, size: float) -> np.ndarray:
    """Buckets of width ``size`` of ``values`` (N,), numbered from 0 at the lowest -> (N,) int64.

    Take one axis of a particle set at a time: reductions over a column of an (N, 3) array are
    several times slower than over the column on its own.
    """
    buckets = np.floor(values / size).astype(np.int64)
    buckets -= buckets.min()
    return buckets


def cluster_labels(particles: np.ndarray, cell_xy: float, cell_theta: float) -> np.ndarray:
    """Cluster index of each particle (N, 3) -> (N,) int, clusters numbered from 0.

    Particles are put in buckets of ``cell_xy`` metres by ``cell_xy`` by ``cell_theta`` radians;
    two buckets are in one cluster when they are neighbours (26-connectivity, the heading axis
    wrapping around at +-pi), directly or through other occupied buckets.
    """
    theta_bins = max(1, int(np.floor(2.0 * np.pi / cell_theta)))
    i, j = bucket_indices(particles[:, 0], cell_xy), bucket_indices(particles[:, 1], cell_xy)
    k = np.floor((wrap_angle(particles[:, 2]) + np.pi) / (2.0 * np.pi) * theta_bins).astype(np.int64) % theta_bins
    size = (int(i.max()) + 1, int(j.max()) + 1)
    keys = (i * size[1] + j) * theta_bins + k
    buckets, bucket_of = np.unique(keys, return_inverse=True)
    bi, bj, bk = buckets // theta_bins // size[1], buckets // theta_bins % size[1], buckets % theta_bins

    # Every bucket against each of its 13 forward neighbours at once: (M, 13) candidate keys.
    ni = bi[:, None] + _HALF_NEIGHBOURHOOD[:, 0]
    nj = bj[:, None] + _HALF_NEIGHBOURHOOD[:, 1]
    nk = (bk[:, None] + _HALF_NEIGHBOURHOOD[:, 2]) % theta_bins
    neighbour = (ni * size[1] + nj) * theta_bins + nk
    pos = np.minimum(np.searchsorted(buckets, neighbour), len(buckets) - 1)
    hit = (ni >= 0) & (ni < size[0]) & (nj >= 0) & (nj < size[1]) & (buckets[pos] == neighbour)
    src, dst = np.nonzero(hit)[0], pos[hit]
    graph = coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(len(buckets),) * 2)
    _, bucket_label = connected_components(graph, directed=False)
    return bucket_label[bucket_of.reshape(-1)]


def estimate_pose(
    particles: np.ndarray,
    weights: np.ndarray,
    method: str = "cluster",
    cell_xy: float = 0.5,
    cell_theta: float = np.deg2rad(10.0),
) -> Estimate:
    """Estimate the pose from particles (N, 3) with normalized weights (N,).

    Parameters
    ----------
    method : {"mean", "cluster"}
        "mean": weighted mean of all particles; "cluster": weighted mean of the heaviest cluster
        (:func:`cluster_labels`), the same as "mean" on a single-mode cloud.
    cell_xy, cell_theta : float
        Bucket size of the clustering, metres and radians (AMCL's kd-tree: 0.5 m, 10 degrees).
    """
    if method not in ESTIMATORS:
        raise LocalizerError(f"unknown estimator {method!r}; choose one of {ESTIMATORS}")
    weights = np.asarray(weights, dtype=float)
    if method == "mean":
        pose = weighted_mean(particles, weights)
        return Estimate(pose, weighted_covariance(particles, weights, pose))
    labels = cluster_labels(particles, cell_xy, cell_theta)
    cluster_weight = np.bincount(labels, weights=weights)
    best = int(np.argmax(cluster_weight))
    members = labels == best
    pose = weighted_mean(particles[members], weights[members])
    covariance = weighted_covariance(particles[members], weights[members], pose)
    return Estimate(pose, covariance, float(cluster_weight[best] / cluster_weight.sum()), len(cluster_weight))
