"""SE(2) composition, and the statistics of the two odometry noise models."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.core.motion import GaussianNoise, OdometryNoise, sample_motion
from localizer.core.se2 import compose, relative, wrap_angle


def as_matrix(pose):
    x, y, t = pose
    return np.array([[np.cos(t), -np.sin(t), x], [np.sin(t), np.cos(t), y], [0.0, 0.0, 1.0]])


def test_issue_example_is_exact():
    moved = compose(np.array([[15.76, -32.98, 5.99]]), np.array([-2.4, 3.7, np.pi / 2]))[0]
    np.testing.assert_array_equal(np.trunc(moved * 100) / 100, [14.53, -28.74, 7.56])
    expected = as_matrix([15.76, -32.98, 5.99]) @ as_matrix([-2.4, 3.7, np.pi / 2])
    np.testing.assert_allclose(moved[:2], expected[:2, 2], atol=1e-12)
    assert moved[2] == pytest.approx(5.99 + np.pi / 2, abs=1e-15)


def test_compose_and_relative_are_inverse():
    rng = np.random.default_rng(0)
    a = np.c_[rng.uniform(-10, 10, (100, 2)), rng.uniform(-4, 4, 100)]
    b = np.c_[rng.uniform(-10, 10, (100, 2)), rng.uniform(-4, 4, 100)]
    delta = relative(a, b)
    back = compose(a, delta)
    np.testing.assert_allclose(back[:, :2], b[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(back[:, 2] - b[:, 2]), 0.0, atol=1e-12)
    for i in range(3):  # the increment is b seen from a
        m = np.linalg.inv(as_matrix(a[i])) @ as_matrix(b[i])
        np.testing.assert_allclose(delta[i, :2], m[:2, 2], atol=1e-12)
    assert np.all((-np.pi <= delta[:, 2]) & (delta[:, 2] < np.pi))


def test_deterministic_motion_is_composition():
    poses = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, -3.0]])
    delta = np.array([0.3, -0.1, 0.5])
    moved = sample_motion(poses, delta, None, np.random.default_rng(0))
    expected = compose(poses, delta)
    np.testing.assert_allclose(moved[:, :2], expected[:, :2], atol=1e-15)
    np.testing.assert_allclose(moved[:, 2], wrap_angle(expected[:, 2]), atol=1e-15)


def test_gaussian_noise_statistics():
    noise = GaussianNoise(sigma_x=0.02, sigma_y=0.01, sigma_theta=0.03, k_trans=0.1, k_rot=0.2)
    delta = np.array([0.3, 0.4, -0.5])  # 0.5 m, 0.5 rad
    samples = noise.sample(delta, 200_000, np.random.default_rng(1))
    np.testing.assert_allclose(samples.mean(axis=0), delta, atol=1e-3)
    np.testing.assert_allclose(samples.std(axis=0), [0.02 + 0.05, 0.01 + 0.05, 0.03 + 0.1], rtol=0.01)
    assert abs(np.corrcoef(samples.T)[0, 1]) < 0.01


def test_odometry_noise_statistics():
    a1, a2, a3, a4 = 0.05, 0.02, 0.02, 0.01  # small enough that no sample's translation flips sign
    noise = OdometryNoise(a1, a2, a3, a4)
    delta = np.array([0.4, 0.3, 1.0])
    rot1, trans = np.arctan2(0.3, 0.4), 0.5
    rot2 = 1.0 - rot1
    samples = noise.sample(delta, 200_000, np.random.default_rng(2))
    got_trans = np.hypot(samples[:, 0], samples[:, 1])
    got_rot1 = np.arctan2(samples[:, 1], samples[:, 0])
    got_rot2 = samples[:, 2] - got_rot1
    expected_std = np.sqrt([a1 * rot1**2 + a2 * trans**2, a3 * trans**2 + a4 * (rot1**2 + rot2**2), a1 * rot2**2 + a2 * trans**2])
    for got, mean, std in zip((got_rot1, got_trans, got_rot2), (rot1, trans, rot2), expected_std):
        assert got.mean() == pytest.approx(mean, abs=5 * std / np.sqrt(len(samples)))
        assert got.std() == pytest.approx(std, rel=0.01)


def test_odometry_noise_backward_and_turn_in_place():
    noise = OdometryNoise(0.05, 0.05, 0.05, 0.01)
    back = noise.sample(np.array([-0.5, 0.0, 0.0]), 50_000, np.random.default_rng(3))
    signed_trans = np.hypot(back[:, 0], back[:, 1]) * np.sign(back[:, 0])
    assert signed_trans.mean() == pytest.approx(-0.5, abs=2e-3)
    np.testing.assert_allclose(back[:, 1:].mean(axis=0), 0.0, atol=2e-3)
    # Reversing is not two half turns (whose alpha1 * pi^2 variance would dominate).
    assert back[:, 2].std() == pytest.approx(np.sqrt(2 * 0.05 * 0.5**2), rel=0.02)
    turn = noise.sample(np.array([0.0, 0.0, 0.8]), 50_000, np.random.default_rng(4))
    assert turn[:, 2].std() == pytest.approx(np.sqrt(0.05) * 0.8, rel=0.02)
    assert np.hypot(turn[:, 0], turn[:, 1]).mean() == pytest.approx(np.sqrt(0.01 * 0.8**2) * np.sqrt(2 / np.pi), rel=0.03)


def test_centimetre_alphas_convert():
    cm = OdometryNoise(0.0005, 0.0005, 0.001, 0.001)
    metres = OdometryNoise.from_centimetres(0.0005, 0.0005, 0.001, 0.001)
    delta_m = np.array([0.3, -0.05, 0.2])
    in_cm = cm.sample(delta_m * [100, 100, 1], 1000, np.random.default_rng(5))
    in_m = metres.sample(delta_m, 1000, np.random.default_rng(5))
    np.testing.assert_allclose(in_cm[:, :2] / 100, in_m[:, :2], atol=1e-12)
    np.testing.assert_allclose(in_cm[:, 2], in_m[:, 2], atol=1e-12)


def test_seeded_generator_reproduces():
    noise = GaussianNoise(0.1, 0.1, 0.1, 0.0, 0.0)
    poses = np.zeros((10, 3))
    a = sample_motion(poses, [1.0, 0.0, 0.0], noise, np.random.default_rng(7))
    b = sample_motion(poses, [1.0, 0.0, 0.0], noise, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_reversing_to_either_side_is_reversing(side):
    """Backing up half a metre with 5 cm of drift to the left or the right: one small turn, a
    negative translation, the turn back (not two turns of nearly pi each)."""
    noise = OdometryNoise(0.05, 0.05, 0.05, 0.01)
    delta = np.array([-0.5, 0.05 * side, 0.0])
    back = noise.sample(delta, 50_000, np.random.default_rng(5))
    rot1 = np.arctan(0.05 / 0.5)  # the heading change towards the direction of travel, magnitude
    trans = np.hypot(0.5, 0.05)
    # The heading is rot1_hat + rot2_hat: two independent draws of variance alpha1 rot^2 + alpha2 trans^2.
    expected = np.sqrt(2 * (0.05 * rot1**2 + 0.05 * trans**2))
    assert back[:, 2].std() == pytest.approx(expected, rel=0.02)
    np.testing.assert_allclose(back.mean(axis=0), delta, atol=5e-3)
