"""Root paths (:mod:`geometry.root_path`) and trail dragging (:mod:`geometry.trail`): the root
travels the stroke's length and faces along it; a dragged trail point is reached by IK."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.animation import pose_at
from geometry.errors import GeometryError
from geometry.fcurve import sample_timed_poses, timing_curve
from geometry.io.rignet import read_rignet
from geometry.rig import Pose, Rig, forward_kinematics, frames_from_positions, rotated_local
from geometry.root_path import path_length, root_path
from geometry.trail import drag_trail_point, joint_trail


def _walker() -> Rig:
    """A root with a 'nose' joint one unit ahead (+Z) and a head above."""
    pos = np.array([[0, 1, 0], [0, 1, 1], [0, 2, 0]], float)
    return Rig(("hips", "nose", "head"), np.array([-1, 0, 0]), frames_from_positions(pos))


def test_travels_the_strokes_length_at_constant_speed() -> None:
    th = np.linspace(0, 1.5 * np.pi, 300)
    stroke = np.stack([2 * np.cos(th), 0.05 * np.sin(7 * th), 2 * np.sin(th)], axis=1)
    length = path_length(stroke * [1, 0, 1])  # on the ground plane y = 0
    assert length == pytest.approx(2 * 1.5 * np.pi, rel=1e-3)
    path = root_path(stroke, 1, 121)
    assert path.frames[0] == 1 and path.frames[-1] == 121 and path.frames.size == 121
    steps = np.linalg.norm(np.diff(path.offsets, axis=0), axis=1)
    assert steps.sum() == pytest.approx(length, rel=0.01)
    np.testing.assert_allclose(steps, length / 120, rtol=0.01)  # constant speed
    assert np.abs(path.offsets[:, 1]).max() < 1e-12  # on the ground
    np.testing.assert_allclose(path.offsets[-1], stroke[-1] * [1, 0, 1] - stroke[0] * [1, 0, 1],
                               atol=1e-12)
    # Facing: tangent of a counter-clockwise (x -> z) arc, turned on through 270 degrees.
    assert np.degrees(path.yaw[-1] - path.yaw[0]) == pytest.approx(-270, abs=2)


def test_root_faces_along_the_tangent() -> None:
    rig = _walker()
    stroke = np.array([[0, 0, 0], [3, 0, 0], [3, 0, 4]], float)
    path = root_path(stroke, 0, 70)
    assert path_length(stroke) == 7.0
    np.testing.assert_allclose(np.degrees(path.yaw[[0, 10, 60]]), [90, 90, 0], atol=1e-9)
    base = Pose.identity(3)
    for i, tangent in ((10, [1, 0, 0]), (60, [0, 0, 1])):
        p = forward_kinematics(rig, path.pose(rig, base, i))[:, :3, 3]
        np.testing.assert_allclose(p[0], [0, 1, 0] + path.offsets[i], atol=1e-12)
        np.testing.assert_allclose(p[1] - p[0], tangent, atol=1e-12)
        np.testing.assert_allclose(p[2] - p[0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(path.offsets[10], [1, 0, 0], atol=1e-12)
    # Facing off: the root only moves.
    still = root_path(stroke, 0, 70, face_path=False)
    assert np.all(still.yaw == 0)
    p = forward_kinematics(rig, still.pose(rig, base, 60))[:, :3, 3]
    np.testing.assert_allclose(p[1] - p[0], [0, 0, 1], atol=1e-12)


def test_turned_rest_root_and_translation_curves() -> None:
    frames = frames_from_positions(np.array([[0, 1, 0], [0, 1, 1]], float))
    frames[0, :3, :3] = Rotation.from_euler("xyz", [20, 40, 70], degrees=True).as_matrix()
    rig = Rig(("hips", "nose"), np.array([-1, 0]), frames)
    stroke = np.array([[0, 0, 0], [-2, 0, 0]], float)
    path = root_path(stroke, 5, 25)
    p = forward_kinematics(rig, path.pose(rig, Pose.identity(2), 20))[:, :3, 3]
    np.testing.assert_allclose(p[1] - p[0], [-1, 0, 0], atol=1e-12)
    curves = path.translation_curves(base=np.array([0.5, 0, 0]))
    poses = [Pose.identity(2), Pose.identity(2)]
    got = sample_timed_poses(poses, [timing_curve([5, 25])] * 2, [15.0, 25.0], translation=curves)
    np.testing.assert_allclose(got[0].translation, [-0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(got[1].translation, [-1.5, 0, 0], atol=1e-12)
    with pytest.raises(GeometryError, match="no length"):
        root_path(np.zeros((4, 3)), 0, 10)


def _arm() -> Rig:
    pos = [[0, 0, 0], [0, 1, 0], [0.2, 1.5, 0], [0.6, 1.5, 0.05], [0.9, 1.5, 0]]
    return Rig(tuple(f"j{i}" for i in range(5)), np.array([-1, 0, 1, 2, 3]),
               frames_from_positions(np.array(pos, float)))


def test_dragged_trail_point_is_reached() -> None:
    rig = _arm()
    rng = np.random.default_rng(2)
    keys = [Pose.identity(5), Pose(Rotation.random(5, random_state=rng).as_quat() * [0.2, 0.2,
                                                                                   0.2, 1])]
    frames = [1, 21]
    trail = joint_trail(rig, frames, keys, None, 4, [1, 11, 21])
    shoulder = forward_kinematics(rig, pose_at(frames, keys, None, 11))[2, :3, 3]
    limb = 0.4 + 0.3  # upper arm and forearm (j2-j3-j4)
    target = trail[1] + np.array([-0.15, -0.2, 0.1])
    assert np.linalg.norm(target - shoulder) < limb
    pose = drag_trail_point(rig, frames, keys, None, 4, 11, target, start=2)
    reached = forward_kinematics(rig, pose)[4, :3, 3]
    assert np.linalg.norm(reached - target) < 0.005 * limb
    before = pose_at(frames, keys, None, 11)
    np.testing.assert_allclose(pose.rotations[:2], before.rotations[:2], atol=1e-12)


@pytest.mark.shared_data
def test_dragged_hand_trail_on_the_mannequin(shared_data) -> None:
    rig = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")
    ix = rig.index
    hand, elbow, shoulder = ix("hand_l"), ix("lowerarm_l"), ix("upperarm_l")
    rest = Pose.identity(rig.n_joints)
    raised = rest.with_rotation(shoulder, rotated_local(rig, rest, shoulder,
                                                        np.array([0, 0, 1.0]), 60.0))
    frames = [1, 25]
    trail = joint_trail(rig, frames, [rest, raised], None, hand, [1, 13, 25])
    p = forward_kinematics(rig, rest)[:, :3, 3]
    limb = np.linalg.norm(p[elbow] - p[shoulder]) + np.linalg.norm(p[hand] - p[elbow])
    # Pull the middle of the trail towards the chest by a fifth of the arm.
    chest = p[ix("spine_03")] if "spine_03" in rig.names else p[0]
    pull = (chest - trail[1]) / np.linalg.norm(chest - trail[1]) * 0.2 * limb
    target = trail[1] + pull
    pose = drag_trail_point(rig, frames, [rest, raised], None, hand, 13, target)
    reached = forward_kinematics(rig, pose)[hand, :3, 3]
    assert np.linalg.norm(reached - target) < 0.005 * limb
    assert np.linalg.norm(trail[1] - target) > 0.15 * limb  # a real drag
