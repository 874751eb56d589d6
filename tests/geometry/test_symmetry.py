"""Left and right (:mod:`geometry.symmetry`): joint pairs from names on every shared rig and from
geometry on an extracted skeleton of the demo character, Flip Pose and copying to the other side.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import resources
from geometry.bones import build_bones
from geometry.io.meshio import load_mesh
from geometry.io.rignet import read_rignet
from geometry.rig import Pose, Rig, forward_kinematics, rotated_local
from geometry.skeleton import extract_skeleton
from geometry.skeleton.io import skeleton_to_rig
from geometry.symmetry import (
    copy_pose_to_other_side,
    geometric_pairs,
    mirror_pose,
    name_pairs,
    rig_symmetry,
)

#: shared rigs and how many left/right pairs their names give
RIG_PAIRS = {"m2m_bird": 20, "m2m_fox": 15, "m2m_human_male": 29, "m2m_shark": 8,
             "m2m_trex": 19, "panda3d_panda": 14}
#: a side in the shared rigs' names: Blender/Unreal suffixes, 3ds Max ``lf``/``rr`` words
SIDE = re.compile(r"(_[LRlr]$)|(_[lr][fr]_)")


def diagonal(rig: Rig) -> float:
    return float(np.linalg.norm(np.ptp(rig.positions, axis=0)))


def rest_asymmetry(rig: Rig) -> float:
    sym = rig_symmetry(rig)
    pos = rig.positions
    far = np.linalg.norm(sym.mirror_points(pos) - pos[sym.counterpart(rig.n_joints)], axis=1)
    return float(far.max()) / diagonal(rig)


def random_pose(rig: Rig, seed: int) -> Pose:
    rng = np.random.default_rng(seed)
    angles = rng.normal(0.0, 25.0, (rig.n_joints, 3))
    return Pose(Rotation.from_euler("xyz", angles, degrees=True).as_quat(),
                rng.normal(0.0, 0.1, 3), rng.uniform(0.8, 1.3, rig.n_joints))


def pair_set(pairs: np.ndarray) -> set[tuple[int, int]]:
    return {(int(a), int(b)) for a, b in pairs}


@pytest.fixture(scope="module")
def rigs(shared_data: Path) -> dict[str, Rig]:
    return {name: read_rignet(shared_data / "rigs" / f"{name}_rig.txt") for name in RIG_PAIRS}


@pytest.fixture(scope="module")
def demo_skeleton():
    return extract_skeleton(load_mesh(resources.demo_character_path()))


def test_name_conventions_pair() -> None:
    names = ["mixamorig:LeftArm", "mixamorig:RightArm", "upperarm.L", "upperarm.R", "thigh_l",
             "thigh_r", "L_hand", "R_hand", "LHipJoint", "RHipJoint", "Bone_lf_leg",
             "Bone_rf_leg", "leftEye", "rightEye", "Arm_LEFT", "Arm_RIGHT", "lhumerus",
             "rhumerus", "hand.l", "Hand.R", "Spine", "LeftUpLeg", "Lower", "Ribs", "Leg"]
    got = {(names[a], names[b]) for a, b in name_pairs(names)}
    assert got == {("mixamorig:LeftArm", "mixamorig:RightArm"), ("upperarm.L", "upperarm.R"),
                   ("thigh_l", "thigh_r"), ("L_hand", "R_hand"), ("LHipJoint", "RHipJoint"),
                   ("Bone_lf_leg", "Bone_rf_leg"), ("leftEye", "rightEye"),
                   ("Arm_LEFT", "Arm_RIGHT"), ("lhumerus", "rhumerus"), ("hand.l", "Hand.R")}
    # the left one comes first whatever the order of the names
    assert name_pairs(["arm_r", "arm_l"]).tolist() == [[1, 0]]


@pytest.mark.shared_data
@pytest.mark.parametrize("name", sorted(RIG_PAIRS))
def test_name_pairs_on_every_shared_rig(rigs: dict[str, Rig], name: str) -> None:
    rig = rigs[name]
    pairs = name_pairs(rig.names)
    assert len(pairs) == RIG_PAIRS[name]
    sided = {i for i, n in enumerate(rig.names) if SIDE.search(n)}
    assert set(pairs.ravel().tolist()) == sided  # every joint that names a side is paired
    for a, b in pairs:  # and only with the same name on the other side
        right = re.sub(r"_L$", "_R", re.sub(r"_l$", "_r", rig.names[a]))
        right = right.replace("_lf_", "_rf_").replace("_lr_", "_rr_")
        assert right == rig.names[b]
    if name != "panda3d_panda":  # artist rigs modelled along x: the left joints are at +x
        # (the shark's back fins stand on the plane, one above the other)
        x = rig.positions[:, 0]
        assert np.all(x[pairs[:, 0]] >= x[pairs[:, 1]] - 1e-6 * diagonal(rig))
        # the geometry pairs the same joints
        assert pair_set(geometric_pairs(rig).pairs) == pair_set(pairs)


@pytest.mark.shared_data
def test_joints_the_names_leave_unpaired_pair_by_geometry(rigs: dict[str, Rig]) -> None:
    base = rigs["m2m_human_male"]
    fingers = ("index", "middle", "pinky", "ring", "thumb")
    names = tuple(f"joint{i}" if n.startswith(fingers) else n for i, n in enumerate(base.names))
    rig = Rig(names, base.parents, base.rest_frames)
    assert len(name_pairs(rig.names)) == 29 - 20
    assert pair_set(rig_symmetry(rig).pairs) == pair_set(name_pairs(base.names))


@pytest.mark.shared_data
def test_rest_symmetry_of_the_shared_rigs(rigs: dict[str, Rig]) -> None:
    """Which shared rigs have a mirror plane to 1e-6 (the bird turns its head, the shark bends
    one tail joint, the panda's helper joints stand anywhere)."""
    asym = {name: rest_asymmetry(rig) for name, rig in rigs.items()}
    assert {n for n, a in asym.items() if a <= 1e-6} == {"m2m_fox", "m2m_human_male",
                                                        "m2m_trex"}
    assert asym["m2m_bird"] < 5e-3 and asym["m2m_shark"] < 5e-3


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["m2m_human_male", "m2m_fox", "m2m_trex"])
def test_flip_pose_mirrors_joint_positions(rigs: dict[str, Rig], name: str) -> None:
    rig = rigs[name]
    sym = rig_symmetry(rig)
    pose = random_pose(rig, 3)  # every joint turned and stretched its own way
    flipped = mirror_pose(rig, pose, sym)
    before = forward_kinematics(rig, pose)[:, :3, 3]
    after = forward_kinematics(rig, flipped)[:, :3, 3]
    other = sym.counterpart(rig.n_joints)
    err = np.linalg.norm(after - sym.mirror_points(before)[other], axis=1).max()
    assert err <= 1e-6 * diagonal(rig)
    assert np.abs(after - before).max() > 0.05 * diagonal(rig)  # the pose really changed
    assert mirror_pose(rig, flipped, sym).equals(pose, atol=1e-9)  # flipping twice: back


@pytest.mark.shared_data
@pytest.mark.parametrize("name", sorted(RIG_PAIRS))
def test_flipping_twice_gives_the_pose_back_on_every_shared_rig(rigs: dict[str, Rig],
                                                                 name: str) -> None:
    rig = rigs[name]
    pose = random_pose(rig, 12)
    flipped = mirror_pose(rig, pose)
    assert not flipped.equals(pose, atol=1e-3)
    assert mirror_pose(rig, flipped).equals(pose, atol=1e-9)


@pytest.mark.shared_data
def test_flip_pose_with_rest_frames_that_are_not_mirror_images(rigs: dict[str, Rig]) -> None:
    """Every joint's rest axes turned at random (as a glTF rig's may be): the rotations are
    mirrored through their world-space meaning, so the positions still mirror."""
    base = rigs["m2m_human_male"]
    frames = base.rest_frames.copy()
    frames[:, :3, :3] = Rotation.random(base.n_joints, random_state=8).as_matrix()
    rig = Rig(base.names, base.parents, frames)
    sym = rig_symmetry(rig)
    pose = random_pose(rig, 9)
    before = forward_kinematics(rig, pose)[:, :3, 3]
    after = forward_kinematics(rig, mirror_pose(rig, pose, sym))[:, :3, 3]
    other = sym.counterpart(rig.n_joints)
    assert np.linalg.norm(after - sym.mirror_points(before)[other], axis=1).max() <= (
        1e-6 * diagonal(rig))
    # copying one bent arm's rotations onto the straight other arm mirrors it
    arm = [rig.index(n) for n in ("upperarm_l", "lowerarm_l")]
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (rig.n_joints, 1))
    quats[arm] = Rotation.random(2, random_state=10).as_quat()
    copied = copy_pose_to_other_side(rig, Pose(quats), arm, sym)
    p = forward_kinematics(rig, copied)[:, :3, 3]
    hands = [rig.index("hand_l"), rig.index("hand_r")]
    assert np.linalg.norm(p[hands[0]] - rig.positions[hands[0]]) > 0.1  # the arm is bent
    assert np.linalg.norm(p[hands[1]] - sym.mirror_points(p[hands[:1]])[0]) <= (
        1e-6 * diagonal(rig))


@pytest.mark.shared_data
def test_flip_turns_a_spine_twist_the_other_way(rigs: dict[str, Rig]) -> None:
    rig = rigs["m2m_human_male"]
    rest = Pose.identity(rig.n_joints)
    spine = rig.index("spine_02")
    up = np.array([0.0, 1.0, 0.0])
    twisted = rest.with_rotation(spine, rotated_local(rig, rest, spine, up, 30.0))
    flipped = mirror_pose(rig, twisted)
    expected = rest.with_rotation(spine, rotated_local(rig, rest, spine, up, -30.0))
    assert flipped.equals(expected, atol=1e-6)


@pytest.mark.shared_data
def test_copy_pose_to_the_other_side(rigs: dict[str, Rig]) -> None:
    rig = rigs["m2m_human_male"]
    ix = rig.index
    sym = rig_symmetry(rig)
    pose = Pose.identity(rig.n_joints)
    arm = [ix("upperarm_l"), ix("lowerarm_l"), ix("hand_l")]
    for j, axis, deg in zip(arm, ([0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0]), (-60, 45, 30),
                            strict=True):
        pose = pose.with_rotation(j, rotated_local(rig, pose, j, np.array(axis), deg))
    pose = pose.with_stretch(1.2, joints=[ix("lowerarm_l")])
    copied = copy_pose_to_other_side(rig, pose, arm)
    other = sym.counterpart(rig.n_joints)
    right = [int(other[j]) for j in arm]
    assert [rig.names[j] for j in right] == ["upperarm_r", "lowerarm_r", "hand_r"]
    p = forward_kinematics(rig, copied)[:, :3, 3]
    # the right arm and hand, and the fingers under them, mirror the left ones
    below = [k for k in range(rig.n_joints) if rig.is_below(k, right[0])]
    assert len(below) == 23  # upper arm, forearm, hand, 5 fingers of 4 joints
    err = np.linalg.norm(p[below] - sym.mirror_points(p[other[below]]), axis=1).max()
    assert err <= 1e-6 * diagonal(rig)
    assert copied.stretch[ix("lowerarm_r")] == pytest.approx(1.2)
    changed = np.flatnonzero(np.abs(copied.rotations - pose.rotations).max(axis=1) > 1e-12)
    assert set(changed.tolist()) <= set(right)
    np.testing.assert_allclose(p[arm], forward_kinematics(rig, pose)[arm, :3, 3])


def test_demo_character_skeleton_pairs_by_geometry_as_by_names(demo_skeleton) -> None:
    rig = build_bones(demo_skeleton).rig  # limbs named arm_l, leg_r ... (Y up, facing +z)
    by_name = name_pairs(rig.names)
    assert {rig.names[a] for a, _ in by_name} >= {"arm_l_0", "arm_l_tip", "leg_l_0",
                                                   "leg_l_tip"}
    by_geometry = geometric_pairs(rig)
    assert pair_set(by_geometry.pairs) == pair_set(by_name)
    assert by_geometry.normal @ [1.0, 0.0, 0.0] > 0.99  # left is +x


def test_extracted_rig_with_generic_names_pairs_its_limbs(demo_skeleton) -> None:
    named = build_bones(demo_skeleton).rig
    generic = skeleton_to_rig(demo_skeleton)  # joints node3, link2_0 ...: no side in the names
    assert not len(name_pairs(generic.names))
    sym = rig_symmetry(generic)
    other = sym.counterpart(generic.n_joints)

    def nearest(name: str) -> int:
        p = named.positions[named.index(name)]
        return int(np.argmin(np.linalg.norm(generic.positions - p, axis=1)))

    for limb in ("arm", "leg"):
        assert other[nearest(f"{limb}_l_tip")] == nearest(f"{limb}_r_tip")
    assert other[nearest("head_tip")] == nearest("head_tip")  # on the plane
    assert len(sym.pairs) >= 10
