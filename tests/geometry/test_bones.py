"""Bones from a skeleton: chains, frames along the tangent with stable roll, posing by positions."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from geometry.bones import (
    build_bones,
    minimal_rotation,
    node_joints,
    pose_from_chain_positions,
    rig_from_skeleton,
)
from geometry.errors import GeometryError
from geometry.rig import Pose, forward_kinematics
from geometry.skeleton.graph import Linkage, NodeKind, Skeleton


def plus_skeleton() -> Skeleton:
    """A centre joint with four limbs; the right arm curves upward (a quarter circle)."""
    nodes = np.array([[0, 0, 0], [0, 1, 0], [-1, 0, 0], [1, 1, 0], [0, -1, 0]], float)
    kinds = np.array([NodeKind.JOINT] + [NodeKind.END] * 4)
    ang = np.linspace(0, np.pi / 2, 30)
    arc = np.column_stack([np.sin(ang), 1 - np.cos(ang), np.zeros_like(ang)])
    links = (
        Linkage(0, 1, np.linspace(nodes[0], nodes[1], 10)),
        Linkage(2, 0, np.linspace(nodes[2], nodes[0], 10)),  # stored end -> root: walked reversed
        Linkage(0, 3, arc),
        Linkage(4, 0, np.linspace(nodes[4], nodes[0], 10)),
    )
    return Skeleton(nodes, kinds, links, 0)


def test_chains_follow_the_linkages_from_the_root() -> None:
    sk = plus_skeleton()
    b = build_bones(sk, bones_per_linkage={2: 3})
    rig = b.rig
    assert rig.names[0] == "root" and rig.parents[0] == -1
    assert len(b.chains) == 4
    assert len(b.chains[2]) == 3 + 1  # three bones closed by the tip joint
    for li, chain in enumerate(b.chains):
        # Every chain starts at the root node and ends on the linkage's far node.
        assert np.allclose(rig.positions[chain[0]], sk.nodes[0])
        far = sk.linkages[li].start if b.reversed_linkage[li] else sk.linkages[li].end
        assert np.allclose(rig.positions[chain[-1]], sk.nodes[far])
        assert np.all(rig.parents[chain[1:]] == chain[:-1])
        assert rig.parents[chain[0]] == 0
    assert b.reversed_linkage.tolist() == [False, True, False, True]
    # The params run along the stored linkage direction: decreasing on reversed linkages.
    assert np.all(np.diff(b.joint_param[b.chains[1]]) < 0)
    assert np.all(np.diff(b.joint_param[b.chains[0]]) > 0)


def test_frames_point_along_the_bone_and_roll_without_twist() -> None:
    b = build_bones(plus_skeleton(), bones_per_linkage=4)
    rig = b.rig
    rot = rig.rest_frames[:, :3, :3]
    assert np.allclose(np.einsum("jab,jcb->jac", rot, rot), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(rot), 1.0)
    chain = b.chains[2]
    for a, c in itertools.pairwise(chain):
        d = rig.positions[c] - rig.positions[a]
        assert np.allclose(rot[a][:, 1], d / np.linalg.norm(d), atol=1e-12)
    # Parallel transport: each frame is its predecessor turned by the minimal rotation.
    for a, c in itertools.pairwise(chain[:-1]):
        expected = minimal_rotation(rot[a][:, 1], rot[c][:, 1]) @ rot[a]
        assert np.allclose(rot[c], expected, atol=1e-12)


def test_node_joints_are_the_joints_on_skeleton_nodes() -> None:
    sk = plus_skeleton()
    b = build_bones(sk, bones_per_linkage=3)
    on = node_joints(b.rig, sk)
    for chain in b.chains:
        # each chain's first joint and its far joint sit on nodes, the two sampled between do not
        assert on[chain].tolist() == [True, False, False, True]


def test_default_bone_count_grows_with_curvature() -> None:
    b = build_bones(plus_skeleton())
    n_bones = [len(c) - 1 for c in b.chains]
    assert n_bones[2] > n_bones[0]  # the curved limb gets more bones than a straight one
    assert all(1 <= k <= 6 for k in n_bones)


def test_pose_from_chain_positions_reaches_targets_and_leaves_others() -> None:
    b = build_bones(plus_skeleton(), bones_per_linkage=3)
    rig = b.rig
    chain = b.chains[2]
    p = rig.positions[chain]
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    target = p[0] + (p - p[0]) @ turn.T
    pose = pose_from_chain_positions(rig, chain, target)
    world = forward_kinematics(rig, pose)
    assert np.allclose(world[chain, :3, 3], target, atol=1e-12)
    others = np.setdiff1d(np.arange(rig.n_joints), np.concatenate([chain, [0]]))
    rest = forward_kinematics(rig, Pose.identity(rig.n_joints))
    untouched = [j for j in others if j not in chain and b.joint_linkage[j] != 2]
    assert np.allclose(world[untouched], rest[untouched], atol=1e-12)
    # Minimal twist: a rigid turn of the whole limb rotates only its first joint.
    moved = np.flatnonzero(np.abs(pose.rotations[:, 3]) < 1 - 1e-12)
    assert moved.tolist() == [int(chain[0])]


def test_bad_input() -> None:
    rig = rig_from_skeleton(plus_skeleton())
    with pytest.raises(GeometryError, match="parent of the next"):
        pose_from_chain_positions(rig, [1, 5], np.zeros((2, 3)))
    with pytest.raises(GeometryError, match="at least one bone"):
        build_bones(plus_skeleton(), bones_per_linkage=0)
    empty = Skeleton(np.zeros((1, 3)), np.array([NodeKind.END]), (), 0)
    with pytest.raises(GeometryError, match="no linkages"):
        rig_from_skeleton(empty)


def test_joints_stay_on_the_limb_when_its_chain_has_repeated_points() -> None:
    # A linkage chain as the extractor gave it on m2m_fox: repeated and jittered points, which
    # make a least-squares curve overshoot far away; the bones must stay on the chain.
    pts = np.array(
        [
            [-0.029, 1.405, 0.949],
            [-0.116, 1.389, 1.189],
            [-0.116, 1.389, 1.189],
            [-0.111, 1.393, 1.205],
            [-0.105, 1.391, 1.188],
            [-0.099, 1.390, 1.199],
            [-0.108, 1.386, 1.209],
            [-0.108, 1.386, 1.209],
            [0.106, 1.360, 1.207],
        ]
    )
    sk = Skeleton(pts[[0, -1]], np.array([NodeKind.JOINT, NodeKind.END]), (Linkage(0, 1, pts),), 0)
    rig = rig_from_skeleton(sk, bones_per_linkage=4)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    slack = 0.1 * np.linalg.norm(hi - lo)
    assert np.all(rig.positions >= lo - slack) and np.all(rig.positions <= hi + slack)


@pytest.mark.shared_data
@pytest.mark.parametrize("name", ["human_man_smpl", "m2m_fox"])
def test_limbs_are_named_by_where_they_point(shared_data, name: str) -> None:
    from pathlib import Path

    import resources
    from geometry.bones import limb_labels
    from geometry.io.meshio import load_mesh
    from geometry.skeleton import extract_skeleton

    path = (Path(resources.demo_character_path()) if name == "human_man_smpl"
            else shared_data / "meshes" / f"{name}.obj")
    skeleton = extract_skeleton(load_mesh(path))
    labels = limb_labels(skeleton)
    rig = build_bones(skeleton).rig
    assert len(set(rig.names)) == rig.n_joints
    tips = {n[: -len("_tip")]: rig.positions[i] for i, n in enumerate(rig.names)
            if n.endswith("_tip")}
    root = rig.positions[0]
    if name == "human_man_smpl":  # Y-up, facing +z: the left hand is at +x
        assert set(labels) == {"head", "spine", "arm_l", "arm_r", "leg_l", "leg_r"}
        assert tips["arm_l"][0] > root[0] + 0.5 > root[0] - 0.5 > tips["arm_r"][0]
        assert tips["head"][1] > root[1] + 0.6 and tips["leg_l"][1] < root[1] - 0.6
        assert tips["leg_l"][0] > tips["leg_r"][0]
    else:  # a quadruped along z: four legs down, told apart front to back, tail behind
        legs = {k for k in tips if k.startswith("leg_")}
        assert legs == {"leg_l_front", "leg_l_back", "leg_r_front", "leg_r_back"}
        assert tips["leg_l_front"][2] > tips["leg_l_back"][2]
        assert tips["leg_l_front"][0] > tips["leg_r_front"][0]
        assert tips["head"][2] > root[2] > tips["tail"][2]
