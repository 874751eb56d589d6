"""Sketch posing's pure steps (:mod:`geometry.posing`) on a small T-shaped rig: the stroke's
curve on its plane, the pose laying a chain along it, the predicted limb, the release pose, and
the depth from a stroke along the shadow."""

from __future__ import annotations

import numpy as np
import pytest

from geometry.camera import CameraState
from geometry.posing import (
    chain_pose,
    joint_positions,
    predict_limb,
    release_pose,
    shadow_depth_curve,
    stroke_curve,
)
from geometry.rig import Pose, Rig, frames_from_positions
from geometry.sketch import limb_chains

#: a body (0-1-2) with two arms off joint 2 (3-4, 5-6)
POSITIONS = np.array(
    [[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 2, 0], [2, 2, 0], [-1, 2, 0], [-2, 2, 0]], float
)
PARENTS = np.array([-1, 0, 1, 2, 3, 2, 5])


@pytest.fixture
def rig() -> Rig:
    return Rig(tuple(f"j{i}" for i in range(7)), PARENTS, frames_from_positions(POSITIONS))


def front_camera() -> CameraState:
    return CameraState((0.0, 1.5, 10.0), (0.0, 1.5, 0.0), (0.0, 1.0, 0.0), 30.0, 400, 300)


def test_stroke_curve_lies_on_the_plane_and_under_the_pixels() -> None:
    cam = front_camera()
    target = np.column_stack([np.linspace(1, 2, 30), np.linspace(2, 3, 30), np.zeros(30)])
    px = cam.project(target)
    curve = stroke_curve(px, cam, point=np.array([1.0, 2.0, 0.0]), normal=np.array([0, 0, -1.0]))
    assert np.allclose(curve[:, 2], 0.0, atol=1e-9)
    # a straight stroke stays straight and keeps its ends
    np.testing.assert_allclose(curve[[0, -1]], target[[0, -1]], atol=1e-9)
    assert np.allclose(curve[:, 1] - curve[:, 0], 1.0, atol=1e-9)

def test_chain_pose_lays_the_arm_along_the_curve_keeping_lengths(rig: Rig) -> None:
    pose = Pose.identity(rig.n_joints)
    curve = np.array([[1.0, 2.0, 0.0], [1.0, 4.0, 0.0]])  # arm straight up
    new, fitted = chain_pose(rig, pose, np.array([3, 4]), curve)
    pos = joint_positions(rig, new)
    np.testing.assert_allclose(pos[[3, 4]], [[1, 2, 0], [1, 3, 0]], atol=1e-12)
    np.testing.assert_allclose(fitted, pos[[3, 4]], atol=1e-12)
    np.testing.assert_allclose(pos[[5, 6]], POSITIONS[[5, 6]], atol=1e-12)  # other arm stays

def test_release_pose_grows_into_an_arm_and_stretch_aims_at_the_stroke_end(rig: Rig) -> None:
    pose = Pose.identity(rig.n_joints)
    pos = joint_positions(rig, pose)
    limbs = limb_chains(rig.parents)
    normal = np.array([0.0, 0.0, -1.0])
    # up the body and on along the right arm, bent up: the chain grows into joints 3-4
    curve = np.array([[0.0, 0, 0], [0, 2, 0], [1, 2, 0], [1, 3, 0]])
    new, chain = release_pose(rig, pose, pos, limbs, np.array([0, 1, 2]), curve, normal=normal)
    assert chain.tolist() == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(joint_positions(rig, new)[[3, 4]], [[1, 2, 0], [1, 3, 0]],
                               atol=1e-9)
    # one arm bone and a long hooked stroke: kept to length, the bone is fitted to the hook's
    # first bone length of stroke (its tip on the hook, between the hook's two directions);
    # stretched, it reaches the stroke's end (its length factor is the stroke's reach)
    hook = np.array([[1.0, 2, 0], [1.5, 2, 0], [1.5, 4, 0]])
    kept, _ = release_pose(rig, pose, pos, limbs, np.array([3, 4]), hook, normal=normal)
    spread, _ = release_pose(rig, pose, pos, limbs, np.array([3, 4]), hook, normal=normal,
                             stretch=True)
    d_kept = joint_positions(rig, kept)[4] - [1.0, 2, 0]
    d_spread = joint_positions(rig, spread)[4] - [1.0, 2, 0]
    assert np.linalg.norm(d_kept) == pytest.approx(1.0) and not kept.is_stretched
    assert 0.5 < d_kept[1] < 0.95 and abs(d_kept[0] - 0.5) < 0.1 and abs(d_kept[2]) < 1e-9
    np.testing.assert_allclose(d_spread, [0.5, 2.0, 0], atol=1e-9)
    assert spread.stretch[4] == pytest.approx(np.hypot(0.5, 2.0), rel=1e-12)

def test_the_release_curve_is_a_nurbs_fit_that_smooths_jitter() -> None:
    cam = front_camera()
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 120)
    line = np.column_stack([1 + t, 2 + t, np.zeros_like(t)])
    px = cam.project(line) + rng.normal(0.0, 1.2, (len(t), 2))  # a shaky hand
    plane = dict(point=np.array([1.0, 2.0, 0.0]), normal=np.array([0.0, 0, -1]))
    raw = stroke_curve(px, cam, **plane)
    fitted = stroke_curve(px, cam, **plane, nurbs=True)
    assert np.allclose(fitted[:, 2], 0.0, atol=1e-9) and len(fitted) == len(raw)
    np.testing.assert_allclose(fitted[[0, -1]], raw[[0, -1]], atol=1e-6)

    def off_line(p: np.ndarray) -> float:  # distance from the line x - y = -1
        return float(np.abs(p[:, 0] - p[:, 1] + 1.0).mean() / np.sqrt(2))

    def kinks(p: np.ndarray) -> float:  # how much the direction wobbles point to point
        return float(np.linalg.norm(np.diff(p, 2, axis=0), axis=1).sum())

    assert off_line(fitted) <= off_line(raw)  # no farther from what was meant
    assert kinks(fitted) < 0.25 * kinks(raw)  # and far less wobbly


def test_joint_positions_are_the_rest_positions_in_the_rest_pose(rig: Rig) -> None:
    pos = joint_positions(rig, Pose.identity(rig.n_joints))
    assert pos.shape == (7, 3)
    np.testing.assert_allclose(pos, POSITIONS, atol=1e-12)


def test_the_predicted_limb_turns_towards_a_short_stroke_or_spreads_over_it(rig: Rig) -> None:
    pos = joint_positions(rig, Pose.identity(rig.n_joints))
    limbs = limb_chains(rig.parents)
    normal = np.array([0.0, 0.0, -1.0])
    # half a bone's length straight up from the right shoulder: the bone turns up, kept long
    curve = np.array([[1.0, 2, 0], [1, 2.25, 0], [1, 2.5, 0]])
    kept = predict_limb(rig, pos, limbs, np.array([3, 4]), curve, normal=normal)
    np.testing.assert_allclose(kept, [[1, 2, 0], [1, 3, 0]], atol=1e-12)
    # stretched, the tip is where the stroke ends
    spread = predict_limb(rig, pos, limbs, np.array([3, 4]), curve, normal=normal, stretch=True)
    np.testing.assert_allclose(spread, [[1, 2, 0], [1, 2.5, 0]], atol=1e-12)


def test_the_depth_curve_from_a_shadow_drawn_right_is_the_limb_in_space() -> None:
    cam = front_camera()
    eye = np.asarray(cam.position)
    # the arm in space: from the shoulder, out and away from the camera
    t = np.linspace(0.0, 1.0, 20)[:, None]
    limb = np.array([1.0, 2.0, 0.0]) + t * np.array([0.6, 0.0, -0.8])
    # what was drawn on the view plane z = 0: each point of the arm along its viewing ray
    s = (eye[2] - 0.0) / (eye[2] - limb[:, 2])
    view = eye + s[:, None] * (limb - eye)
    # its shadow on the ground y = 0, drawn from anywhere (it is moved under the shoulder)
    ground = limb * [1.0, 0.0, 1.0] + [0.3, 0.0, 0.2]
    depth = shadow_depth_curve(view, cam, ground, limb[0], up=np.array([0.0, 1.0, 0.0]),
                               height=0.0)
    assert depth.shape == limb.shape
    np.testing.assert_allclose(depth, limb, atol=1e-9)
