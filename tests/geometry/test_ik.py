"""Inverse kinematics (:mod:`geometry.ik`): two-bone with a pole, FABRIK on a tail, targets out of
reach, pinned joints, on small rigs and on the mannequin's artist rig (shared data)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.ik import (
    Pin,
    chain_to,
    fabrik_ik,
    hold_pins,
    limb_start,
    pins_from_pose,
    pole_position,
    solve_ik,
    two_bone_ik,
)
from geometry.io.rignet import read_rignet
from geometry.rig import Pose, Rig, forward_kinematics, frames_from_positions, rotated_local


def positions(rig: Rig, pose: Pose) -> np.ndarray:
    return forward_kinematics(rig, pose)[:, :3, 3]


def bone_lengths(rig: Rig, pose: Pose) -> np.ndarray:
    p = positions(rig, pose)
    has = rig.parents >= 0
    return np.linalg.norm(p[has] - p[rig.parents[has]], axis=1)


def changed_joints(before: Pose, after: Pose) -> set[int]:
    d = np.minimum(np.abs(before.rotations - after.rotations).max(axis=1),
                   np.abs(before.rotations + after.rotations).max(axis=1))
    return set(np.flatnonzero(d > 1e-12).tolist())


def moved_and_held(rig: Rig, pose: Pose, shift: list[float], joint: int, axis: np.ndarray,
                   turn: float, pins: Sequence[Pin]) -> tuple[Pose, Pose, np.ndarray]:
    """``pose`` shifted and turned about ``axis`` at ``joint`` (the edit), the pins held on it,
    and the held pose's joint frames."""
    edited = Pose(pose.rotations, pose.translation + np.array(shift), pose.stretch)
    edited = edited.with_rotation(joint, rotated_local(rig, edited, joint, axis, turn))
    held = hold_pins(rig, edited, pins)
    return edited, held, forward_kinematics(rig, held)


def angle_to_pole(a: np.ndarray, c: np.ndarray, b: np.ndarray, pole: np.ndarray) -> float:
    """Angle (degrees) between the middle joint's and the pole's offsets from the line a-c."""
    u = (c - a) / np.linalg.norm(c - a)
    vb = (b - a) - ((b - a) @ u) * u
    vp = (pole - a) - ((pole - a) @ u) * u
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(vb, vp)), vb @ vp)))


@pytest.fixture
def body() -> Rig:
    """A trunk (0-1-2) with a two-bone arm 3-4-5 and a hand tip 6, and a ten-joint tail 7..16."""
    pos = [[0, 0, 0], [0, 1, 0], [0, 2, 0], [0.2, 2, 0], [0.6, 2, 0.05], [0.9, 2, 0], [1.0, 2, 0]]
    parents = [-1, 0, 1, 2, 3, 4, 5]
    for i in range(10):
        pos.append([0, 0, -0.1 * (i + 1)])
        parents.append(0 if i == 0 else 6 + i)
    names = tuple(f"j{i}" for i in range(len(pos)))
    return Rig(names, np.array(parents), frames_from_positions(np.array(pos, float)))


@pytest.fixture(scope="module")
def mannequin(shared_data) -> Rig:
    return read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt")


def test_limb_start_walks_up_to_a_branching_joint(body: Rig) -> None:
    assert limb_start(body, 5) == 1  # trunk and arm leave the root beside the tail
    assert limb_start(body, 16) == 7
    assert limb_start(body, 1) == 1
    np.testing.assert_array_equal(chain_to(body, 5), [1, 2, 3, 4, 5])
    np.testing.assert_array_equal(chain_to(body, 5, start=3), [3, 4, 5])
    with pytest.raises(GeometryError, match="not an ancestor"):
        chain_to(body, 5, start=8)


def test_limb_start_on_the_mannequin(mannequin: Rig) -> None:
    ix = mannequin.index
    assert limb_start(mannequin, ix("hand_l")) == ix("clavicle_l")
    assert limb_start(mannequin, ix("foot_r")) == ix("thigh_r")
    assert limb_start(mannequin, ix("index_03_l")) == ix("index_01_l")


def test_two_bone_reaches_with_the_elbow_towards_the_pole(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)
    target = np.array([0.5, 2.4, 0.3])
    for pole in ([0.4, 2.0, -1.0], [0.4, 3.0, 0.0], [0.4, 1.0, 0.5]):
        new = two_bone_ik(body, pose, 5, target, pole=np.array(pole))
        p = positions(body, new)
        limb = np.linalg.norm(np.diff(positions(body, pose)[[3, 4, 5]], axis=0), axis=1).sum()
        assert np.linalg.norm(p[5] - target) <= 1e-3 * limb
        np.testing.assert_allclose(p[3], [0.2, 2, 0], atol=1e-12)  # the shoulder stays
        assert angle_to_pole(p[3], p[5], p[4], np.array(pole)) < 1e-6
        np.testing.assert_allclose(bone_lengths(body, new), bone_lengths(body, pose), atol=1e-12)
        assert changed_joints(pose, new) <= {3, 4}


def test_two_bone_on_the_mannequin_arm(mannequin: Rig) -> None:
    ix = mannequin.index
    pose = Pose.identity(mannequin.n_joints)
    p0 = positions(mannequin, pose)
    a, b, c = ix("upperarm_l"), ix("lowerarm_l"), ix("hand_l")
    limb = np.linalg.norm(p0[b] - p0[a]) + np.linalg.norm(p0[c] - p0[b])
    target = p0[a] + np.array([0.1, -0.3, 0.25])  # hand forward and down, in reach
    pole = p0[b] + np.array([0.0, 0.0, -0.5])  # elbow backwards
    new = two_bone_ik(mannequin, pose, c, target, pole=pole)
    p = positions(mannequin, new)
    assert np.linalg.norm(p[c] - target) <= 1e-3 * limb
    np.testing.assert_allclose(p[a], p0[a], atol=1e-12)
    assert angle_to_pole(p[a], p[c], p[b], pole) < 1e-6
    assert changed_joints(pose, new) == {a, b}
    np.testing.assert_allclose(bone_lengths(mannequin, new), bone_lengths(mannequin, pose),
                               atol=1e-9)
    # solve_ik on the default chain (clavicle, upper arm, forearm, hand) reaches as well
    new = solve_ik(mannequin, pose, c, target)
    assert np.linalg.norm(positions(mannequin, new)[c] - target) <= 1e-3 * limb
    assert changed_joints(pose, new) <= {ix("clavicle_l"), a, b}


def test_two_bone_without_pole_keeps_the_bend_plane(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)  # the elbow bends towards +z at rest
    new = two_bone_ik(body, pose, 5, np.array([0.7, 2.0, 0.0]))
    p = positions(body, new)
    assert np.linalg.norm(p[5] - [0.7, 2.0, 0.0]) < 1e-12
    assert abs(p[4, 1] - 2.0) < 1e-12 and p[4, 2] > 0.05  # bends more, in the same plane


def test_the_default_pole_keeps_the_bend(body: Rig) -> None:
    pose = two_bone_ik(body, Pose.identity(body.n_joints), 5, np.array([0.6, 2.3, 0.2]),
                       pole=np.array([0.5, 1.0, -0.5]))
    pole = pole_position(body, pose, 5)
    p = positions(body, pose)
    u = (p[5] - p[3]) / np.linalg.norm(p[5] - p[3])
    assert abs((pole - p[4]) @ u) < 1e-12  # off the elbow, square to the limb
    length = np.linalg.norm(p[4] - p[3]) + np.linalg.norm(p[5] - p[4])
    assert np.linalg.norm(pole - p[4]) == pytest.approx(length, abs=1e-12)
    assert angle_to_pole(p[3], p[5], p[4], pole) < 1e-6
    # reaching nearer along the limb, the elbow stays in its plane with or without the pole
    target = p[3] + 0.9 * (p[5] - p[3])
    with_pole = two_bone_ik(body, pose, 5, target, pole=pole)
    assert with_pole.equals(two_bone_ik(body, pose, 5, target), atol=1e-9)
    target = np.array([0.4, 2.2, 0.35])
    q = positions(body, two_bone_ik(body, pose, 5, target, pole=pole))
    assert angle_to_pole(q[3], q[5], q[4], pole) < 1e-6
    near = pole_position(body, pose, 5, distance=0.1)
    assert np.linalg.norm(near - p[4]) == pytest.approx(0.1, abs=1e-12)


def test_fabrik_reaches_on_a_ten_joint_tail(body: Rig) -> None:
    tail = np.arange(7, 17)
    pose = Pose.identity(body.n_joints)
    pose = pose.with_rotation(9, Rotation.from_euler("x", 20, degrees=True).as_quat())
    before = positions(body, pose)
    length = 1.0
    for target in ([0.3, 0.4, -0.5], [0.0, -0.6, -0.2], [0.5, 0.0, 0.1]):
        new = fabrik_ik(body, pose, 16, np.array(target))
        p = positions(body, new)
        assert np.linalg.norm(p[16] - target) <= 1e-3 * length
        np.testing.assert_allclose(p[7], before[7], atol=1e-12)
        np.testing.assert_allclose(bone_lengths(body, new), bone_lengths(body, pose), atol=1e-12)
        assert changed_joints(pose, new) <= set(tail[:-1].tolist())
        np.testing.assert_allclose(p[:7], before[:7], atol=1e-12)  # body and arm stay


def test_fabrik_pole_turns_the_bend_towards_it(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)
    target = np.array([0.0, 0.0, -0.7])
    pole = np.array([0.0, 1.0, -0.35])
    new = fabrik_ik(body, pose, 16, target + np.array([0.1, 0, 0]), pole=pole)
    p = positions(body, new)
    assert np.linalg.norm(p[16] - target - np.array([0.1, 0, 0])) <= 1e-3
    inner = p[8:16]
    assert np.all(inner[:, 1] > -1e-9) and inner[:, 1].max() > 0.1  # the tail arches up


def test_unreachable_straightens_or_stretches(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)
    target = np.array([0.0, 1.2, -1.6])  # 2.0 from the tail's start (length 1)
    start = positions(body, pose)[7]
    u = (target - start) / np.linalg.norm(target - start)
    new = fabrik_ik(body, pose, 16, target)
    p = positions(body, new)
    off = (p[7:17] - start) - np.outer((p[7:17] - start) @ u, u)
    assert np.abs(off).max() < 1e-12  # laid straight towards the target
    np.testing.assert_allclose(np.linalg.norm(p[16] - start), 0.9, atol=1e-12)
    assert not new.is_stretched
    stretched = fabrik_ik(body, pose, 16, target, stretch=True)
    p = positions(body, stretched)
    assert np.linalg.norm(p[16] - target) < 1e-12
    factor = (np.linalg.norm(target - start) + 0.0) / 0.9
    np.testing.assert_allclose(stretched.stretch[8:17], factor, atol=1e-12)
    np.testing.assert_allclose(stretched.stretch[:8], 1.0)
    # two-bone: straight towards a far target, or both bones stretched by one factor
    far = np.array([2.0, 2.5, 0.0])
    new = two_bone_ik(body, pose, 5, far)
    p = positions(body, new)
    assert np.linalg.norm(np.cross(p[4] - p[3], far - p[3])) < 1e-12
    assert np.linalg.norm(np.cross(p[5] - p[3], far - p[3])) < 1e-12
    new = two_bone_ik(body, pose, 5, far, stretch=True)
    assert np.linalg.norm(positions(body, new)[5] - far) < 1e-12
    assert new.stretch[4] == pytest.approx(new.stretch[5]) and new.stretch[4] > 1.5


def test_a_target_too_near_folds_the_limb(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)
    p0 = positions(body, pose)
    l1, l2 = np.linalg.norm(p0[4] - p0[3]), np.linalg.norm(p0[5] - p0[4])
    target = p0[3] + np.array([0.0, 0.01, 0.0])  # nearer than |l1 - l2| to the shoulder
    p = positions(body, two_bone_ik(body, pose, 5, target))
    np.testing.assert_allclose(p[5], p0[3] + abs(l1 - l2) * np.array([0.0, 1.0, 0.0]),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p[4] - p[3]), l1, atol=1e-12)


def test_pinned_feet_stay_while_the_hips_move(mannequin: Rig) -> None:
    ix = mannequin.index
    feet = [ix("foot_l"), ix("foot_r")]
    pose = Pose.identity(mannequin.n_joints)
    pose = two_bone_ik(mannequin, pose, feet[0], positions(mannequin, pose)[feet[0]]
                       + [0.05, 0.02, 0.1])  # a step forward first
    pins = pins_from_pose(mannequin, pose, feet)
    before = forward_kinematics(mannequin, pose)
    legs = {ix(n) for n in ("thigh_l", "calf_l", "thigh_r", "calf_r", "foot_l", "foot_r")}
    for shift, turn in (([0.0, -0.12, 0.05], 0.0), ([0.04, -0.08, -0.02], 15.0),
                        ([0.0, -0.2, 0.0], -25.0)):
        edited, held, after = moved_and_held(mannequin, pose, shift, ix("pelvis"),
                                             np.array([0, 1.0, 0.2]), turn, pins)
        np.testing.assert_allclose(after[feet, :3, 3], before[feet, :3, 3], atol=1e-6, rtol=0)
        np.testing.assert_allclose(after[feet, :3, :3], before[feet, :3, :3], atol=1e-6, rtol=0)
        toes = [ix("ball_l"), ix("ball_r")]
        np.testing.assert_allclose(after[toes, :3, 3], before[toes, :3, 3], atol=1e-6, rtol=0)
        assert changed_joints(edited, held) <= legs
        np.testing.assert_allclose(bone_lengths(mannequin, held), bone_lengths(mannequin, pose),
                                   atol=1e-9)
    # hips raised past the legs' reach: the legs straighten towards the feet, or stretch
    raised = Pose(pose.rotations, pose.translation + np.array([0.0, 0.15, 0.0]), pose.stretch)
    held = hold_pins(mannequin, raised, pins)
    gap = np.linalg.norm(positions(mannequin, held)[feet] - before[feet, :3, 3], axis=1)
    assert np.all(gap > 0.05)
    held = hold_pins(mannequin, raised, pins, stretch=True)
    np.testing.assert_allclose(positions(mannequin, held)[feet], before[feet, :3, 3], atol=1e-6,
                               rtol=0)
    assert held.stretch[ix("calf_l")] > 1.0 and held.stretch[ix("calf_r")] > 1.0


def test_pinned_tip_of_a_long_chain_stays(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)
    pose = fabrik_ik(body, pose, 16, np.array([0.2, -0.3, -0.6]))
    pins = pins_from_pose(body, pose, [16])
    before = positions(body, pose)[16]
    edited = pose.with_rotation(7, Rotation.from_euler("y", 30, degrees=True).as_quat())
    held = hold_pins(body, edited, pins)
    np.testing.assert_allclose(positions(body, held)[16], before, atol=1e-6, rtol=0)
    # pinning the root holds it through the translation
    pins = pins_from_pose(body, pose, [0])
    moved = Pose(pose.rotations, [0.3, 0.1, 0.0], pose.stretch)
    np.testing.assert_allclose(positions(body, hold_pins(body, moved, pins))[0], 0.0,
                               atol=1e-12)


def test_bad_input_is_refused(body: Rig) -> None:
    pose = Pose.identity(body.n_joints)
    with pytest.raises(GeometryError, match="two bones"):
        two_bone_ik(body, pose, 1, np.zeros(3))
    with pytest.raises(GeometryError, match="finite 3D point"):
        fabrik_ik(body, pose, 16, np.array([np.nan, 0, 0]))
    with pytest.raises(GeometryError, match="starts its limb"):
        fabrik_ik(body, pose, 1, np.zeros(3))
    with pytest.raises(GeometryError, match="outside the rig"):
        limb_start(body, 99)


def test_pinned_feet_of_the_extracted_demo_character() -> None:
    """The demo character's extracted legs have six and seven bones: FABRIK holds the pins."""
    import resources
    from geometry.bones import build_bones
    from geometry.io.meshio import load_mesh
    from geometry.skeleton import extract_skeleton

    rig = build_bones(extract_skeleton(load_mesh(resources.demo_character_path()))).rig
    ix = rig.index
    feet = [ix("leg_l_5"), ix("leg_r_4")]  # above the toes' tips
    assert chain_to(rig, feet[0]).size > 3 and chain_to(rig, feet[1]).size > 3
    pose = Pose.identity(rig.n_joints)
    pins = pins_from_pose(rig, pose, feet)
    before = forward_kinematics(rig, pose)
    root = ix("root")
    for shift, turn in (([0.0, -0.1, 0.05], 0.0), ([0.05, -0.15, 0.0], 10.0)):
        edited, held, after = moved_and_held(rig, pose, shift, root, np.array([0.0, 1.0, 0.0]),
                                             turn, pins)
        np.testing.assert_allclose(after[feet, :3, 3], before[feet, :3, 3], atol=1e-6, rtol=0)
        np.testing.assert_allclose(after[feet, :3, :3], before[feet, :3, :3], atol=1e-9, rtol=0)
        legs = {int(j) for f in feet for j in chain_to(rig, f)}
        assert changed_joints(edited, held) <= legs
        np.testing.assert_allclose(bone_lengths(rig, held), bone_lengths(rig, pose), atol=1e-9)
