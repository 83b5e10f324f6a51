"""The range-bearing landmark model: the formula, known and unknown correspondence, the filter's update."""

from __future__ import annotations

import math

import numpy as np
import pytest

from localizer.core.config import FilterConfig
from localizer.core.filter import ParticleFilter
from localizer.core.landmarks import LandmarkMap, LandmarkModel, LandmarkParams
from localizer.errors import LocalizerError

from drives import room_map

LANDMARKS = LandmarkMap(np.array([3, 10, 42]), np.array([[2.0, 1.0], [-1.0, 4.0], [6.0, 5.5]]))


def formula(pose, sensor_pose, z, landmark, sigma_r, sigma_phi) -> float:
    """log N(r - r_t; sigma_r) + log N(wrap(phi - phi_t); sigma_phi), one pose, one reading, in plain math."""
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    sx, sy, st = x + c * sensor_pose[0] - s * sensor_pose[1], y + s * sensor_pose[0] + c * sensor_pose[1], theta + sensor_pose[2]
    r_t = math.hypot(landmark[0] - sx, landmark[1] - sy)
    phi_t = math.atan2(landmark[1] - sy, landmark[0] - sx) - st
    dphi = math.remainder(z[1] - phi_t, 2 * math.pi)
    log_n = lambda e, sigma: -0.5 * (e / sigma) ** 2 - math.log(sigma * math.sqrt(2 * math.pi))  # noqa: E731
    return log_n(z[0] - r_t, sigma_r) + log_n(dphi, sigma_phi)


@pytest.mark.parametrize("sensor_pose", [(0.0, 0.0, 0.0), (0.3, -0.1, 0.5)])
def test_known_correspondence_is_the_formula_summed_over_observations(sensor_pose):
    rng = np.random.default_rng(0)
    params = LandmarkParams(sigma_r=0.2, sigma_phi=0.1)
    model = LandmarkModel(LANDMARKS, params)
    poses = np.column_stack([rng.uniform(-2, 6, (50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    ids = np.array([42, 3, 3])
    ranges, bearings = np.array([4.0, 1.5, 2.5]), np.array([0.3, -3.0, 3.1])  # bearings near +-pi: the wrap matters
    got = model.log_weights(poses, ranges, bearings, ids, np.array(sensor_pose))
    rows = {3: 0, 10: 1, 42: 2}
    expected = [
        sum(formula(p, sensor_pose, (r, phi), LANDMARKS.xy[rows[i]], 0.2, 0.1) for i, r, phi in zip(ids, ranges, bearings))
        for p in poses
    ]
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


def test_squash_scales_the_log_likelihood_and_no_observation_weighs_nothing():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5]])
    full = LandmarkModel(LANDMARKS).log_weights(poses, [2.0], [0.4], [3])
    half = LandmarkModel(LANDMARKS, LandmarkParams(squash=0.5)).log_weights(poses, [2.0], [0.4], [3])
    np.testing.assert_allclose(half, 0.5 * full)
    out = np.full(2, 7.0)
    assert LandmarkModel(LANDMARKS).log_weights(poses, [], [], [], out=out) is out
    np.testing.assert_array_equal(out, 0.0)


def test_the_true_pose_is_the_most_likely():
    truth = np.array([1.0, 2.0, 0.3])
    d = LANDMARKS.xy - truth[:2]
    ranges, bearings = np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0]) - truth[2]
    candidates = truth + np.array([[0, 0, 0], [0.1, 0, 0], [0, -0.1, 0], [0, 0, 0.05]])
    log_w = LandmarkModel(LANDMARKS).log_weights(candidates, ranges, bearings, LANDMARKS.ids)
    assert log_w.argmax() == 0


def test_unknown_correspondence_picks_the_most_likely_landmark_and_equals_known_when_far_apart():
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.normal(1.0, 0.3, (40, 2)), rng.normal(0.0, 0.1, 40)])
    truth = np.array([1.0, 1.0, 0.0])
    d = LANDMARKS.xy - truth[:2]
    ranges, bearings = np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])
    known = LandmarkModel(LANDMARKS).log_weights(poses, ranges, bearings, LANDMARKS.ids)
    unknown_model = LandmarkModel(LANDMARKS, LandmarkParams(correspondence="unknown"))
    # The landmarks are metres apart at sigmas of 10 cm and 3 degrees: the association is the truth.
    np.testing.assert_allclose(unknown_model.log_weights(poses, ranges, bearings, LANDMARKS.ids), known)
    np.testing.assert_allclose(LandmarkModel(LANDMARKS).log_weights(poses, ranges, bearings, [-1, -1, -1]), known)
    np.testing.assert_array_equal(unknown_model.nearest(poses, ranges, bearings), np.tile(LANDMARKS.ids, (40, 1)))


def test_unknown_correspondence_is_the_maximum_over_landmarks_per_particle():
    # Two landmarks side by side: each particle explains the reading by the one that suits it best.
    lm = LandmarkMap(np.array([0, 1]), np.array([[3.0, 0.5], [3.0, -0.5]]))
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    ranges, bearings = np.array([3.0]), np.array([0.0])
    model = LandmarkModel(lm, LandmarkParams(correspondence="unknown"))
    each = np.column_stack([LandmarkModel(lm).log_weights(poses, ranges, bearings, [i]) for i in (0, 1)])
    np.testing.assert_allclose(model.log_weights(poses, ranges, bearings, [-1]), each.max(axis=1))
    nearest = model.nearest(poses, ranges, bearings)[:, 0]
    np.testing.assert_array_equal(nearest, lm.ids[each.argmax(axis=1)])
    np.testing.assert_array_equal(nearest[1:], [0, 1])  # the landmark on the particle's side


def test_bad_ids_and_maps_are_clear_errors():
    model = LandmarkModel(LANDMARKS)
    with pytest.raises(LocalizerError, match="id.*7.*not in the landmark map"):
        model.log_weights(np.zeros((1, 3)), [1.0], [0.0], [7])
    with pytest.raises(LocalizerError, match="1 ranges, 2 bearings"):
        model.log_weights(np.zeros((1, 3)), [1.0], [0.0, 1.0], [3])
    with pytest.raises(LocalizerError, match="duplicate landmark id.*5"):
        LandmarkMap(np.array([5, 1, 5]), np.zeros((3, 2)))
    with pytest.raises(LocalizerError, match="correspondence"):
        LandmarkParams(correspondence="guess")
    with pytest.raises(LocalizerError, match="sigma_r"):
        LandmarkParams(sigma_r=0.0)


def test_filter_update_landmarks_concentrates_the_cloud_and_needs_a_map():
    map = room_map()
    config = FilterConfig(particles=2000, initial_particles_factor=1.0, seed=3)
    truth = np.array([4.0, 3.0, 0.2])
    d = LANDMARKS.xy - truth[:2]
    ranges, bearings = np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0]) - truth[2]
    pf = ParticleFilter(map, config, range_max=None, landmarks=LANDMARKS)
    pf.initialize_pose(truth + np.array([0.2, -0.2, 0.1]), np.diag([0.3, 0.3, 0.1]) ** 2)
    before = np.linalg.norm(pf.estimate().pose[:2] - truth[:2])
    pf.update_landmarks(ranges, bearings, LANDMARKS.ids)
    est = pf.estimate()
    assert np.linalg.norm(est.pose[:2] - truth[:2]) < min(before, 0.1)
    assert abs(est.pose[2] - truth[2]) < 0.05
    with pytest.raises(LocalizerError, match="range_max is not known"):
        pf.update(np.ones(3), np.zeros(3), laser_pose=np.zeros(3))
    with pytest.raises(LocalizerError, match="need a landmark map"):
        ParticleFilter(map, config, range_max=10.0).update_landmarks(ranges, bearings, LANDMARKS.ids)


def test_the_configuration_has_a_landmarks_section():
    config = FilterConfig.from_dict({"landmarks": {"sigma_r": 0.05, "correspondence": "unknown"}})
    assert config.landmarks == LandmarkParams(sigma_r=0.05, correspondence="unknown")
    with pytest.raises(LocalizerError, match="landmarks"):
        FilterConfig.from_dict({"landmarks": {"sigma_r": "far"}})
