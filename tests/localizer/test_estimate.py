"""Pose estimates: circular means across the +-pi seam, covariance, the heaviest cluster."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.errors import LocalizerError
from localizer.core.estimate import cluster_labels, estimate_pose


def cloud(rng, centre, n, sigma=(0.1, 0.1, 0.05)):
    points = centre + rng.standard_normal((n, 3)) * sigma
    points[:, 2] = (points[:, 2] + np.pi) % (2 * np.pi) - np.pi
    return points


def test_circular_mean_across_the_seam():
    particles = np.array([[0.0, 0.0, np.pi - 0.1], [0.0, 0.0, -np.pi + 0.1], [0.0, 0.0, -np.pi + 0.3]])
    pose = estimate_pose(particles, np.array([1.0, 1.0, 0.0]), "mean").pose
    assert abs(abs(pose[2]) - np.pi) < 1e-12  # not 0, which a plain mean would give
    pose = estimate_pose(particles, np.array([1.0, 0.0, 1.0]), "mean").pose
    assert pose[2] == pytest.approx(-np.pi + 0.1)


def test_covariance_matches_numpy_and_wraps_heading():
    rng = np.random.default_rng(0)
    particles = cloud(rng, np.array([2.0, -1.0, np.pi]), 5000, sigma=(0.3, 0.2, 0.1))
    weights = rng.random(5000)
    cov = estimate_pose(particles, weights, "mean").covariance
    unwrapped = particles.copy()
    unwrapped[:, 2] = np.unwrap(np.where(unwrapped[:, 2] < 0, unwrapped[:, 2] + 2 * np.pi, unwrapped[:, 2]))
    reference = np.cov(unwrapped.T, aweights=weights, bias=True)
    np.testing.assert_allclose(cov, reference, rtol=1e-3, atol=1e-6)
    assert np.sqrt(cov[2, 2]) == pytest.approx(0.1, rel=0.05)


def test_heaviest_cluster_of_a_multimodal_cloud():
    rng = np.random.default_rng(1)
    a = cloud(rng, np.array([0.0, 0.0, 0.5]), 3000)
    b = cloud(rng, np.array([10.0, 5.0, -2.0]), 3000)
    c = cloud(rng, np.array([-8.0, 3.0, 3.1]), 1000)
    particles = np.vstack([a, b, c])
    weights = np.r_[np.full(3000, 1.0), np.full(3000, 0.6), np.full(1000, 2.5)]  # weights: 3000, 1800, 2500
    weights /= weights.sum()
    est = estimate_pose(particles, weights, "cluster")
    assert est.clusters == 3
    np.testing.assert_allclose(est.pose, [0.0, 0.0, 0.5], atol=0.02)
    assert est.weight == pytest.approx(3000 / 7300)
    assert np.sqrt(est.covariance[0, 0]) == pytest.approx(0.1, rel=0.1)
    mean = estimate_pose(particles, weights, "mean")
    assert np.hypot(*mean.pose[:2]) > 2.0  # the plain mean lies between the modes


def test_a_cluster_straddling_the_seam_is_one_cluster():
    rng = np.random.default_rng(2)
    particles = cloud(rng, np.array([1.0, 1.0, np.pi]), 4000, sigma=(0.1, 0.1, 0.1))
    assert len(np.unique(cluster_labels(particles, 0.5, np.deg2rad(10)))) == 1
    est = estimate_pose(particles, np.full(4000, 1 / 4000), "cluster")
    assert est.clusters == 1 and est.weight == pytest.approx(1.0)
    assert abs(abs(est.pose[2]) - np.pi) < 0.01


def test_opposite_headings_at_one_place_are_two_clusters():
    rng = np.random.default_rng(3)
    particles = np.vstack([cloud(rng, np.array([0.0, 0.0, 0.0]), 1000), cloud(rng, np.array([0.0, 0.0, np.pi]), 1500)])
    est = estimate_pose(particles, np.full(2500, 1 / 2500), "cluster")
    assert est.clusters == 2
    assert abs(abs(est.pose[2]) - np.pi) < 0.02


def test_unknown_estimator():
    with pytest.raises(LocalizerError):
        estimate_pose(np.zeros((3, 3)), np.full(3, 1 / 3), "median")
