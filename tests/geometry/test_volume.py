"""The joint-volume step of the dual-resolution pipeline (geometry.volume)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial.transform import Rotation

from geometry.errors import GeometryError
from geometry.rig import Pose, Rig, frames_from_positions, skinning_matrices
from geometry.skinning import lbs_precompute, lbs_solve
from geometry.volume import _face_terms, patch_volumes, volume_apply, volume_precompute
from tests.geometry.test_skinning import closed_cylinder, volume


@pytest.fixture(scope="module")
def bent_arm():
    """A capped cylinder along z (0..4) with joints at 0, 2 and 4, blended across the middle,
    and the LBS skin of its middle joint bent 90°."""
    v, f = closed_cylinder(n_around=32, n_along=41)
    rig = Rig(("a", "b", "c"), np.array([-1, 0, 1]),
              frames_from_positions(np.array([[0, 0, 0], [0, 0, 2.0], [0, 0, 4.0]])))
    t = np.clip((v[:, 2] - 1.5) / 1.0, 0, 1)
    w = sp.csr_array(np.column_stack([1 - t, t, np.zeros_like(t)]))
    pose = Pose.identity(3).with_rotation(1, Rotation.from_euler("x", 90, degrees=True).as_quat())
    mats = skinning_matrices(rig, pose)
    skinned = lbs_solve(lbs_precompute(v, w), mats)
    return v, f, rig, w, mats, skinned


def volumes_of(vc, vertices, mats):
    return patch_volumes(vc, vertices, mats)[0]


def test_rest_pose_and_rigid_motions_are_left_alone(bent_arm) -> None:
    v, f, rig, w, _, _ = bent_arm
    vc = volume_precompute(v, f, w, rig)
    assert vc is not None
    ident = np.tile(np.eye(4), (rig.n_joints, 1, 1))
    np.testing.assert_allclose(volume_apply(vc, v, ident), v, atol=1e-12)
    r = Rotation.from_euler("xyz", [30, -50, 70], degrees=True).as_matrix()
    move = np.eye(4)
    move[:3, :3] = r
    move[:3, 3] = [0.3, -2.0, 1.0]
    moved = v @ r.T + move[:3, 3]
    out = volume_apply(vc, moved, np.tile(move, (rig.n_joints, 1, 1)))
    np.testing.assert_allclose(out, moved, atol=1e-9)


def test_a_collapsed_elbow_gets_its_volume_back(bent_arm) -> None:
    v, f, rig, w, mats, skinned = bent_arm
    vc = volume_precompute(v, f, w, rig)
    b = list(vc.joints).index(1)
    before = volumes_of(vc, skinned, mats)[b] / vc.rest_volume[b] - 1.0
    out = volume_apply(vc, skinned, mats)
    after = volumes_of(vc, out, mats)[b] / vc.rest_volume[b] - 1.0
    assert before < -0.05  # LBS collapses the bent elbow
    assert abs(after) < 0.25 * abs(before), (before, after)
    # The whole closed tube's volume comes back too, and only the patches moved.
    v0, v1, v2 = volume(v, f), volume(skinned, f), volume(out, f)
    assert abs(v2 - v0) < abs(v1 - v0)
    untouched = np.asarray(vc.falloff.sum(axis=0)).ravel() == 0
    assert untouched.any()
    np.testing.assert_array_equal(out[untouched], skinned[untouched])


def test_the_strength_sets_the_share_of_the_change_undone(bent_arm) -> None:
    v, f, rig, w, mats, skinned = bent_arm
    full = volume_apply(volume_precompute(v, f, w, rig), skinned, mats)
    half = volume_apply(volume_precompute(v, f, w, rig, strength=0.5), skinned, mats)
    step_full = np.linalg.norm(full - skinned, axis=1).max()
    step_half = np.linalg.norm(half - skinned, axis=1).max()
    assert step_half == pytest.approx(0.5 * step_full, rel=1e-6)
    with pytest.raises(GeometryError, match="strength"):
        volume_precompute(v, f, w, rig, strength=1.5)


def test_a_smoothing_region_limits_what_the_step_moves(bent_arm) -> None:
    v, f, rig, w, mats, skinned = bent_arm
    region = np.where(v[:, 0] > 0, 1.0, 0.0)  # one side of the tube
    vc = volume_precompute(v, f, w, rig, region=region)
    out = volume_apply(vc, skinned, mats)
    np.testing.assert_array_equal(out[region == 0], skinned[region == 0])
    assert np.abs(out[region == 1] - skinned[region == 1]).max() > 1e-3


def test_a_part_turning_about_another_joint_keeps_the_patch_volume() -> None:
    # A hip (joint a) whose patch takes in the top of a leg that turns about its own joint b:
    # two closed pieces, each moved rigidly by one bone.
    body, fb = closed_cylinder(n_around=24, n_along=7, length=0.6)
    body = body * [0.3, 0.3, 1.0] - [0.0, 0.0, 0.3]
    leg, fl = closed_cylinder(n_around=24, n_along=21, length=4.0)
    leg = leg * [0.45, 0.45, -1.0] + [0.8, 0.0, 0.3]
    v = np.vstack([body, leg])
    f = np.vstack([fb, fl + len(body)])
    rig = Rig(("a", "b", "c"), np.array([-1, 0, 1]),
              frames_from_positions(np.array([[0, 0, 0], [0.8, 0, 0], [0.8, 0, -4.0]])))
    w = np.zeros((len(v), 3))
    w[: len(body), 0] = 1.0
    w[len(body):, 1] = 1.0
    w = sp.csr_array(w)
    vc = volume_precompute(v, f, w, rig)
    assert vc is not None and 0 in vc.joints
    a = list(vc.joints).index(0)
    in_patch = np.asarray(vc.falloff[[a]].toarray()).ravel() > 0
    assert in_patch[len(body):].any()  # the hip's patch holds some of the leg
    # the leg swings forward about its own joint (an axis that misses the hip)
    pose = Pose.identity(3).with_rotation(1, Rotation.from_euler("y", 90, degrees=True).as_quat())
    mats = skinning_matrices(rig, pose)
    skinned = lbs_solve(lbs_precompute(v, w), mats)
    # Measured from the posed hip, the patch's fan volume swings with the leg ...
    det, n2 = _face_terms(skinned, vc.faces)
    hip = mats[0, :3, 3] + mats[0, :3, :3] @ rig.positions[0]
    swung = (vc.face_falloff[[a]] @ det - hip @ (vc.face_falloff[[a]] @ n2).ravel()) / 6.0
    assert abs(swung[0] / vc.rest_volume[a] - 1.0) > 0.05
    # ... but from where each face's own bone carries the hip, nothing changed, and the step
    # leaves both rigid pieces where the skin put them.
    np.testing.assert_allclose(volumes_of(vc, skinned, mats), vc.rest_volume, rtol=1e-9)
    np.testing.assert_allclose(volume_apply(vc, skinned, mats), skinned, atol=1e-12)


def test_faces_with_an_unweighted_vertex_leave_the_rest_pose_alone(bent_arm) -> None:
    # A rig read onto a repaired mesh leaves the vertices the repair added without weights.
    # The arm is moved off the origin, so that an apex pulled towards it would show.
    v, f, _, w, _, _ = bent_arm
    shift = np.array([3.0, 1.0, 0.5])
    v = v + shift
    rig = Rig(("a", "b", "c"), np.array([-1, 0, 1]),
              frames_from_positions(np.array([[0, 0, 0], [0, 0, 2.0], [0, 0, 4.0]]) + shift))
    bare = sp.lil_array(w)
    bare[np.flatnonzero((np.abs(v[:, 2] - 2.5) < 0.06) & (v[:, 0] > shift[0]))] = 0.0
    vc = volume_precompute(v, f, sp.csr_array(bare), rig)
    ident = np.tile(np.eye(4), (rig.n_joints, 1, 1))
    np.testing.assert_allclose(volumes_of(vc, v, ident), vc.rest_volume, rtol=1e-12)
    np.testing.assert_allclose(volume_apply(vc, v, ident), v, atol=1e-12)
