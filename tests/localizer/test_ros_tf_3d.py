"""The transform buffer's general (non-planar) path against scipy's rotations: interpolation of
tilted transforms, chains walked both ways, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from localizer.io.ros_tf import TransformBuffer, laser_mount, quaternion_matrix, transform_matrix


def quaternion(rotation: Rotation) -> tuple[float, float, float, float]:
    return tuple(float(v) for v in rotation.as_quat())  # scipy's order is ROS's: x, y, z, w


@pytest.mark.parametrize("turn", [0.3, 2.5])  # a short arc (slerp proper) and one past 90 degrees
def test_a_tilted_transform_interpolates_as_scipys_slerp(turn: float) -> None:
    start = Rotation.from_euler("xyz", [0.2, -0.1, 0.4])
    end = Rotation.from_euler("xyz", [0.25, 0.05, 0.4 + turn])
    tf = TransformBuffer()
    tf.add("odom", "base", 1_000, (0.0, 0.0, 0.1), quaternion(start), static=False)
    tf.add("odom", "base", 2_000, (1.0, -2.0, 0.3), quaternion(end), static=False)
    matrix = tf.lookup("odom", "base", 1_250)
    expected = Slerp([0.0, 1.0], Rotation.concatenate([start, end]))([0.25])[0].as_matrix()
    np.testing.assert_allclose(matrix[:3, :3], expected, atol=1e-9)
    np.testing.assert_allclose(matrix[:3, 3], [0.25, -0.5, 0.15], atol=1e-12)  # translation linear in time
    np.testing.assert_allclose(tf.lookup("odom", "base", 2_000)[:3, :3], end.as_matrix(), atol=1e-12)
    assert tf.lookup("odom", "base", 999) is None and tf.lookup("odom", "base", 2_001) is None  # no extrapolation
    # The inverse direction of the same chain.
    np.testing.assert_allclose(tf.lookup("base", "odom", 1_250), np.linalg.inv(matrix), atol=1e-12)
    # Its planar part: the projected x axis's heading.
    pose = tf.lookup_pose("odom", "base", 1_250)
    assert pose[2] == pytest.approx(np.arctan2(matrix[1, 0], matrix[0, 0]))


def test_a_chain_through_a_tilted_mount_composes_the_matrices() -> None:
    tf = TransformBuffer()
    tf.add("odom", "base", 1_000, (1.0, 2.0, 0.0), quaternion(Rotation.from_euler("z", 0.5)), static=False)
    tf.add("odom", "base", 3_000, (2.0, 2.0, 0.0), quaternion(Rotation.from_euler("z", 0.7)), static=False)
    mount = Rotation.from_euler("xyz", [0.1, 0.05, -0.3])
    tf.add("base", "laser", 0, (0.2, 0.0, 0.3), quaternion(mount), static=True)
    got = tf.lookup("odom", "laser", 2_000)
    base = transform_matrix((1.5, 2.0, 0.0), quaternion(Rotation.from_euler("z", 0.6)))
    np.testing.assert_allclose(got, base @ transform_matrix((0.2, 0.0, 0.3), quaternion(mount)), atol=1e-12)
    assert tf.lookup("odom", "laser", 4_000) is None  # the moving edge is not known then
    assert tf.lookup("odom", "camera", 2_000) is None  # no such frame


def test_bad_quaternions_and_tilted_lasers_are_refused() -> None:
    for bad in ((0.0, 0.0, 0.0, 0.0), (np.nan, 0.0, 0.0, 1.0)):
        with pytest.raises(ValueError, match="invalid quaternion"):
            quaternion_matrix(*bad)
    tilted = transform_matrix((0.0, 0.0, 0.0), quaternion(Rotation.from_euler("x", np.deg2rad(30))))
    with pytest.raises(ValueError, match="tilted 30 deg"):
        laser_mount(tilted)
    upside_down = transform_matrix((0.1, 0.0, 0.0), quaternion(Rotation.from_euler("xyz", [np.pi, 0.0, 0.2])))
    pose, flipped = laser_mount(upside_down)
    assert flipped and pose == pytest.approx([0.1, 0.0, 0.2])
