"""Bone stretch: length factors in the pose, forward kinematics, interpolation, chain posing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from geometry.animation import Clip, keys_to_clip, pose_at, sample_key_poses
from geometry.bones import pose_from_chain_positions
from geometry.easing import ease
from geometry.errors import GeometryError
from geometry.rig import (
    STRETCH_RANGE,
    Pose,
    Rig,
    forward_kinematics,
    local_rest_transforms,
    skinning_matrices,
)


def _rotated_chain(n: int = 5, seed: int = 3) -> Rig:
    """A bent chain whose rest frames are rotated (so local offsets are not world offsets)."""
    rng = np.random.default_rng(seed)
    frames = np.tile(np.eye(4), (n, 1, 1))
    frames[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    frames[:, :3, 3] = np.cumsum(rng.normal(size=(n, 3)), axis=0)
    return Rig(tuple(f"j{i}" for i in range(n)), np.arange(-1, n - 1), frames)


def test_child_lands_at_scaled_rest_offset_rotated() -> None:
    rig = _rotated_chain()
    rng = np.random.default_rng(11)
    q = Rotation.random(rig.n_joints, random_state=rng).as_quat()
    factors = np.array([1.0, 1.5, 0.5, 2.0, 1.25])
    pose = Pose(q, np.array([0.3, -0.2, 0.1]), factors)
    world = forward_kinematics(rig, pose)
    offsets = local_rest_transforms(rig)[:, :3, 3]
    for j in range(1, rig.n_joints):
        p = j - 1
        # the parent's world frame moves the child's rest offset, scaled by the child's factor
        want = world[p, :3, :3] @ (factors[j] * offsets[j]) + world[p, :3, 3]
        np.testing.assert_allclose(world[j, :3, 3], want, atol=1e-12)
        # the bone's length is the rest length times the factor
        got_len = np.linalg.norm(world[j, :3, 3] - world[p, :3, 3])
        assert got_len == pytest.approx(factors[j] * np.linalg.norm(offsets[j]), rel=1e-12)
    # rotations are those of the unstretched pose: stretch only moves joints
    plain = forward_kinematics(rig, Pose(q, pose.translation))
    np.testing.assert_allclose(world[:, :3, :3], plain[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(world[0], plain[0], atol=1e-12)  # the root ignores its factor


def test_skinning_matrices_stay_rigid() -> None:
    rig = _rotated_chain()
    pose = Pose.identity(rig.n_joints).with_stretch(3.0, joints=[2, 3])
    m = skinning_matrices(rig, pose)
    lin = m[:, :3, :3]
    np.testing.assert_allclose(lin @ np.swapaxes(lin, 1, 2), np.tile(np.eye(3), (5, 1, 1)),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(lin), 1.0, atol=1e-12)
    # joints 0-1 do not move, joint 2 onwards translate along the stretched bones
    np.testing.assert_allclose(m[:2], np.tile(np.eye(4), (2, 1, 1)), atol=1e-12)
    assert np.abs(m[2, :3, 3]).max() > 0.1


def test_pose_helpers_carry_stretch_and_validate() -> None:
    base = Pose.identity(4)
    assert not base.is_stretched
    np.testing.assert_array_equal(base.stretch, np.ones(4))
    s = base.with_stretch(2.0, joints=[1])
    assert s.is_stretched and s.stretch.tolist() == [1.0, 2.0, 1.0, 1.0]
    r = s.with_rotation(2, Rotation.from_euler("x", 30, degrees=True).as_quat())
    assert r.stretch.tolist() == [1.0, 2.0, 1.0, 1.0]
    assert not r.equals(base.with_rotation(2, r.rotations[2]))
    assert r.equals(base.with_rotation(2, r.rotations[2]).with_stretch(2.0, joints=[1]))
    assert s.with_stretch(1.0).equals(base)
    with pytest.raises(ValueError):
        s.stretch[0] = 3.0  # frozen like the rotations
    lo, hi = STRETCH_RANGE
    for bad in (np.nan, np.inf, lo / 2, hi * 2, 0.0, -1.0):
        with pytest.raises(GeometryError, match="length factors"):
            Pose(base.rotations, stretch=[1.0, bad, 1.0, 1.0])
    with pytest.raises(GeometryError, match="one factor per joint"):
        Pose(base.rotations, stretch=[1.0, 2.0])


def test_interpolation_blends_stretch_with_the_easing_weight() -> None:
    rng = np.random.default_rng(5)
    q = Rotation.random(3, random_state=rng).as_quat()
    a = Pose(q, np.zeros(3))
    b = Pose(q, np.zeros(3), np.array([1.0, 2.0, 0.5]))
    for easing in ("LINEAR", "SINE_IN_OUT", "CUBIC_IN"):
        mid = pose_at([10, 30], [a, b], [easing, "LINEAR"], 20)
        w = float(ease(easing, np.array([0.5]))[0])
        np.testing.assert_allclose(mid.stretch, [1.0, 1.0 + w, 1.0 - 0.5 * w], atol=1e-15)
        quarter = pose_at([10, 30], [a, b], [easing, "LINEAR"], 15)
        w4 = float(ease(easing, np.array([0.25]))[0])
        assert quarter.stretch[1] == pytest.approx(1.0 + w4, abs=1e-15)
    # keys come back exactly, outside the range the nearest key holds
    poses = sample_key_poses([10, 30], [a, b], None, [0, 10, 30, 99])
    for p, want in zip(poses, (a, a, b, b)):
        np.testing.assert_array_equal(p.stretch, want.stretch)
    assert not Pose.identity(3).is_stretched


def test_clip_carries_stretch() -> None:
    q = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    a = Pose(q)
    b = Pose(q, stretch=[1.0, 3.0, 1.0])
    clip = keys_to_clip([1, 5], [a, b], ["LINEAR"] * 2, start=1, end=5, fps=24)
    assert clip.is_stretched and clip.stretches.shape == (5, 3)
    np.testing.assert_allclose(clip.stretches[:, 1], [1.0, 1.5, 2.0, 2.5, 3.0], atol=1e-15)
    assert clip.pose(2).stretch[1] == pytest.approx(2.0)
    assert clip.pose_at_time(0.5 / 24).stretch[1] == pytest.approx(1.25)
    plain = Clip("c", 24.0, [0.0, 1.0], np.tile(q, (2, 1, 1)), np.zeros((2, 3)))
    assert not plain.is_stretched and plain.stretches.shape == (2, 3)
    with pytest.raises(GeometryError, match="stretches"):
        Clip("c", 24.0, [0.0], q[None], np.zeros((1, 3)), stretches=np.ones((1, 2)))


def test_chain_positions_with_stretch_reach_targets_exactly() -> None:
    rig = _rotated_chain(6, seed=8)
    rng = np.random.default_rng(2)
    base = Pose(Rotation.random(6, random_state=rng).as_quat(), np.zeros(3),
                np.array([1.0, 1.0, 1.3, 1.0, 1.0, 0.7]))
    world = forward_kinematics(rig, base)[:, :3, 3]
    chain = np.array([1, 2, 3, 4, 5])
    targets = world[chain].copy()
    steps = rng.normal(size=(4, 3))
    targets[1:] = targets[0] + np.cumsum(steps, axis=0)  # any lengths, any directions
    stretched = pose_from_chain_positions(rig, chain, targets, base_pose=base, stretch=True)
    got = forward_kinematics(rig, stretched)[:, :3, 3]
    np.testing.assert_allclose(got[chain], targets, atol=1e-9)
    np.testing.assert_allclose(got[0], world[0], atol=1e-12)  # off the chain: unchanged
    assert stretched.stretch[0] == 1.0 and stretched.stretch[1] == 1.0  # chain[0] not stretched
    rest_len = np.linalg.norm(local_rest_transforms(rig)[:, :3, 3], axis=1)
    np.testing.assert_allclose(stretched.stretch[chain[1:]],
                               np.linalg.norm(steps, axis=1) / rest_len[chain[1:]], rtol=1e-9)
    # without stretch the chain keeps the base pose's lengths and only points at the targets
    kept = pose_from_chain_positions(rig, chain, targets, base_pose=base)
    np.testing.assert_array_equal(kept.stretch, base.stretch)
    got2 = forward_kinematics(rig, kept)[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(np.diff(got2[chain], axis=0), axis=1),
                               np.linalg.norm(np.diff(world[chain], axis=0), axis=1), rtol=1e-9)
    d_got = np.diff(got2[chain], axis=0)
    d_want = steps
    cos = np.einsum("ij,ij->i", d_got, d_want) / (
        np.linalg.norm(d_got, axis=1) * np.linalg.norm(d_want, axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def test_chain_stretch_is_kept_within_range() -> None:
    frames = np.tile(np.eye(4), (3, 1, 1))
    frames[:, 1, 3] = [0.0, 1.0, 2.0]
    rig = Rig(("a", "b", "c"), np.array([-1, 0, 1]), frames)
    far = np.array([[0, 0, 0], [0, 100.0, 0], [0, 101.0, 0]])
    pose = pose_from_chain_positions(rig, [0, 1, 2], far, stretch=True)
    assert pose.stretch[1] == STRETCH_RANGE[1]
    got = forward_kinematics(rig, pose)[:, :3, 3]
    np.testing.assert_allclose(got[1], [0, STRETCH_RANGE[1], 0], atol=1e-12)
