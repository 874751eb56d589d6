"""Forward-kinematics helpers of :mod:`geometry.rig` for FK posing: turning a joint about a
world axis, the Rig dock's Euler angles, the quaternion product, and the frames of one joint's
ancestors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.rig import (
    Pose,
    Rig,
    ancestor_frames,
    forward_kinematics,
    frames_from_positions,
    local_euler_degrees,
    quat_from_euler_degrees,
    quat_multiply,
    rotated_local,
)


def _chain_rig() -> Rig:
    """Three joints along +x."""
    frames = frames_from_positions(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float))
    return Rig(("a", "b", "c"), np.array([-1, 0, 1]), frames)


def test_rotated_local_turns_the_joint_about_the_world_axis() -> None:
    rig = _chain_rig()
    pose = Pose.identity(3).with_rotation(0, Rotation.from_euler("x", 90, degrees=True).as_quat())
    # turning joint 1 by 90 deg about world z swings joint 2 from (2,0,0) to (1,1,0)
    q = rotated_local(rig, pose, 1, np.array([0.0, 0.0, 1.0]), 90.0)
    world = forward_kinematics(rig, pose.with_rotation(1, q))
    np.testing.assert_allclose(world[2, :3, 3], [1.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(world[1, :3, 3], [1.0, 0.0, 0.0], atol=1e-12)


def test_rotated_local_ignores_the_axis_length_and_composes_with_the_joint_rotation() -> None:
    rig = _chain_rig()
    pose = Pose.identity(3)
    # at rest (no parent turn) the world axis is the local one: 30 + 30 deg about z is 60
    q1 = rotated_local(rig, pose, 1, np.array([0.0, 0.0, 5.0]), 30.0)
    q2 = rotated_local(rig, pose.with_rotation(1, q1), 1, np.array([0.0, 0.0, 1.0]), 30.0)
    want = Rotation.from_euler("z", 60, degrees=True)
    assert (Rotation.from_quat(q2) * want.inv()).magnitude() == pytest.approx(0.0, abs=1e-12)


def test_euler_angles_are_extrinsic_xyz_degrees_and_round_trip() -> None:
    angles = np.array([10.0, -20.0, 35.0])
    q = quat_from_euler_degrees(angles)
    # extrinsic x then y then z: R = Rz Ry Rx
    rz, ry, rx = (Rotation.from_rotvec(np.radians(a) * e) for a, e in
                  zip(angles[::-1], np.eye(3)[::-1], strict=True))
    assert ((rz * ry * rx).inv() * Rotation.from_quat(q)).magnitude() == pytest.approx(
        0.0, abs=1e-12)
    np.testing.assert_allclose(local_euler_degrees(q), angles, atol=1e-10)


def test_quat_multiply_composes_like_scipy_in_xyzw_order_and_broadcasts() -> None:
    a = Rotation.random(50, random_state=1)
    b = Rotation.random(50, random_state=2)
    q = quat_multiply(a.as_quat(), b.as_quat())
    assert q.shape == (50, 4)
    np.testing.assert_allclose(q, (a * b).as_quat(), atol=1e-15)
    # (0, 0, 0, 1) is the identity on either side; one quaternion broadcasts over many
    ident = np.array([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(quat_multiply(ident, b.as_quat()), b.as_quat())
    np.testing.assert_allclose(quat_multiply(a.as_quat()[:1, None], b.as_quat()[None]),
                               (a[:1] * b).as_quat()[None], atol=1e-15)


def test_quat_multiply_does_not_normalize() -> None:
    # i j = k, and scaled parts stay scaled (dual quaternions multiply pure ones)
    i, j = np.array([2.0, 0.0, 0.0, 0.0]), np.array([0.0, 3.0, 0.0, 0.0])
    np.testing.assert_array_equal(quat_multiply(i, j), [0.0, 0.0, 6.0, 0.0])
    np.testing.assert_array_equal(quat_multiply(j, i), [0.0, 0.0, -6.0, 0.0])


def test_ancestor_frames_are_the_forward_kinematics_of_the_path() -> None:
    # two roots, rest frames turned, a branching joint; every joint turned and stretched
    rng = np.random.default_rng(4)
    parents = np.array([-1, -1, 0, 2, 2, 4, 1])
    frames = frames_from_positions(rng.normal(size=(7, 3)))
    frames[:, :3, :3] = Rotation.random(7, random_state=5).as_matrix()
    rig = Rig(tuple("abcdefg"), parents, frames)
    pose = Pose(Rotation.random(7, random_state=6).as_quat(), [0.3, -0.2, 0.5],
                rng.uniform(0.5, 2.0, 7))
    world = forward_kinematics(rig, pose)
    for joint, path in ((5, [0, 2, 4, 5]), (6, [1, 6]), (0, [0])):
        idx, got = ancestor_frames(rig, pose, joint)
        np.testing.assert_array_equal(idx, path)
        np.testing.assert_allclose(got, world[path], atol=1e-12)
