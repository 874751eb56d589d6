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
    shadow_depth,
    shadow_depth_curve,
    stroke_curve,
    stroke_polyline,
)
from geometry.rig import Pose, Rig, frames_from_positions
from geometry.sketch import limb_chains
from tests.rigs import T_POSITIONS, t_rig

#: a body (0-1-2) with two arms off joint 2 (3-4, 5-6)
POSITIONS = T_POSITIONS


@pytest.fixture
def rig() -> Rig:
    return t_rig()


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


# -- drawn as a user would: mouse strokes with hand jitter (tests/bench/bench_posing.py) ---------

#: the T-rex's left hind leg (shared/data rigs/m2m_trex_rig.txt): thigh, shin, metatarsus, foot
TREX_LEG = np.array([
    [0.226800429, 1.00000933, -0.359571205], [0.274423199, 0.620351957, -0.0520061735],
    [0.259429589, 0.432037345, -0.339075658], [0.256757277, 0.211498954, -0.244783374],
    [0.270208315, 0.0877577806, -0.18249719],
])


@pytest.fixture
def leg() -> Rig:
    return Rig(tuple(f"leg{i}" for i in range(5)), np.arange(-1, 4),
               frames_from_positions(TREX_LEG))


def leg_target(directions: list[list[float]]) -> np.ndarray:
    d = np.asarray(directions, dtype=float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lengths = np.linalg.norm(np.diff(TREX_LEG, axis=0), axis=1)
    return np.vstack([TREX_LEG[:1], TREX_LEG[0] + np.cumsum(lengths[:, None] * d, axis=0)])


def leg_error(rig: Rig, pose: Pose, target: np.ndarray) -> float:
    got = joint_positions(rig, pose)
    return float(np.linalg.norm(got - target, axis=1).mean()
                 / np.linalg.norm(np.diff(target, axis=0), axis=1).sum())


def px_per_unit() -> float:
    """The leg's shortest bone (the foot) is 40 px on screen."""
    return 40.0 / np.linalg.norm(np.diff(TREX_LEG, axis=0), axis=1).min()


def test_a_z_shaped_leg_drawn_with_sharp_corners_is_posed_where_it_was_drawn(leg: Rig) -> None:
    from tests.bench.bench_posing import camera_looking, mouse_stroke

    # seen from the side (along -x), the leg zig-zags down: every joint turns 120 degrees
    ang = np.radians([-30.0, -150.0, -30.0, -150.0])
    target = leg_target([[0.0, np.sin(a), np.cos(a)] for a in ang])
    cam = camera_looking(target.mean(axis=0), np.array([-1.0, 0, 0]), px_per_unit())
    _, _, forward = cam.frame()
    pose = Pose.identity(leg.n_joints)
    pos = joint_positions(leg, pose)
    for seed in range(3):
        px = mouse_stroke(cam, target, np.random.default_rng(seed))
        curve = stroke_polyline(px, cam, point=pos[0], normal=forward)
        new, chain = release_pose(leg, pose, pos, limb_chains(leg.parents), np.arange(5), curve,
                                  normal=forward)
        assert chain.tolist() == [0, 1, 2, 3, 4]
        assert leg_error(leg, new, target) < 0.01


def test_a_leg_turned_in_space_takes_its_depth_from_the_shadow(leg: Rig) -> None:
    from tests.bench.bench_posing import camera_looking, mouse_stroke

    # the thigh and the metatarsus turn towards the side view: short on screen, the shadow
    # running along the viewing rays
    target = leg_target([[0.8, -0.4, 0.3], [-0.3, -0.7, -0.6], [0.9, -0.3, 0.2],
                         [0.2, -0.3, 0.9]])
    up, height = np.array([0.0, 1.0, 0.0]), -0.05
    side = camera_looking(target.mean(axis=0), np.array([-1.0, 0, 0]), px_per_unit())
    shadow = target * [1, 0, 1] + [0, height, 0]
    top = camera_looking(shadow.mean(axis=0), -up, px_per_unit(), np.array([0.0, 0, -1]))
    _, _, forward = side.frame()
    pose = Pose.identity(leg.n_joints)
    pos = joint_positions(leg, pose)
    for seed in range(3):
        rng = np.random.default_rng(seed)
        view = stroke_polyline(mouse_stroke(side, target, rng), side, point=pos[0],
                               normal=forward)
        pose1, _ = chain_pose(leg, pose, np.arange(5), view)
        ground = stroke_polyline(mouse_stroke(top, shadow, rng), top, point=up * height,
                                 normal=up)
        depth = shadow_depth(view, side, ground, joint_positions(leg, pose1), up=up,
                             height=height)
        assert not depth.from_lengths and depth.message == ""
        new, _ = chain_pose(leg, pose1, np.arange(5), depth.positions)
        assert leg_error(leg, new, target) < 0.02


def test_a_view_from_straight_above_takes_depth_from_the_bone_lengths_and_says_so(
    leg: Rig,
) -> None:
    from tests.bench.bench_posing import camera_looking, mouse_stroke

    # the leg points down, away from a view looking straight down at it: its shadow is its
    # image, no depth in it
    target = leg_target([[0.3, -0.9, 0.3], [-0.5, -0.8, 0.2], [0.4, -0.9, -0.3],
                         [0.6, -0.5, 0.7]])
    up, height = np.array([0.0, 1.0, 0.0]), -0.05
    top = camera_looking(target.mean(axis=0), -up, px_per_unit(), np.array([0.0, 0, -1]))
    _, _, forward = top.frame()
    pose = Pose.identity(leg.n_joints)
    pos = joint_positions(leg, pose)
    rng = np.random.default_rng(3)
    view = stroke_polyline(mouse_stroke(top, target, rng), top, point=pos[0], normal=forward)
    pose1, _ = chain_pose(leg, pose, np.arange(5), view)
    shadow = target * [1, 0, 1] + [0, height, 0]
    ground = stroke_polyline(mouse_stroke(top, shadow, rng), top, point=up * height, normal=up)
    depth = shadow_depth(view, top, ground, joint_positions(leg, pose1), up=up, height=height)
    assert depth.from_lengths and "depth comes from its length" in depth.message
    new, _ = chain_pose(leg, pose1, np.arange(5), depth.positions)
    # lengths kept, each bone's depth from its length, pointing away from the view: the leg
    assert leg_error(leg, new, target) < 0.02


def test_a_stroke_folded_by_its_depth_does_not_grow_the_chain() -> None:
    # a limb 0-1-2-3 that forks at its tip into 4-5 and 6-7
    pts = np.array([[0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0], [0.1, 3.15, 0], [0.1, 3.3, 0],
                    [-0.1, 3.15, 0], [-0.1, 3.3, 0]], float)
    rig = Rig(tuple(f"j{i}" for i in range(8)), np.array([-1, 0, 1, 2, 3, 4, 3, 6]),
              frames_from_positions(pts))
    pose = Pose.identity(rig.n_joints)
    pos = joint_positions(rig, pose)
    # the limb turned towards the viewer: its image is short and folds back at the end
    curve = np.array([[0.0, 0, 0], [0, 1, 0], [0, 1.5, 0], [0.15, 1.35, 0]])
    _, chain = release_pose(rig, pose, pos, limb_chains(rig.parents), np.arange(4), curve,
                            normal=np.array([0.0, 0, -1]))
    assert chain.tolist() == [0, 1, 2, 3]
