"""Sketch-pose undo commands on a Document and QUndoStack, and the controller's pure steps
(stroke to plane curve, chain pose) on a small T-shaped rig."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack

from app.commands.sketch_commands import SketchPoseCommand, new_stroke_id
from app.controllers.sketch_controller import chain_pose, joint_positions, stroke_curve
from app.document.document import Document, DocumentState
from geometry.camera import CameraState
from geometry.errors import GeometryError
from geometry.rig import Pose, Rig, frames_from_positions

#: a body (0-1-2) with two arms off joint 2 (3-4, 5-6)
POSITIONS = np.array(
    [[0, 0, 0], [0, 1, 0], [0, 2, 0], [1, 2, 0], [2, 2, 0], [-1, 2, 0], [-2, 2, 0]], float
)
PARENTS = np.array([-1, 0, 1, 2, 3, 2, 5])


@pytest.fixture
def rig() -> Rig:
    return Rig(tuple(f"j{i}" for i in range(7)), PARENTS, frames_from_positions(POSITIONS))


@pytest.fixture
def doc(rig: Rig) -> Document:
    return Document(DocumentState(rig=rig, pose=Pose.identity(rig.n_joints)))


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


def test_a_depth_stroke_merges_into_its_view_stroke(doc: Document, rig: Rig) -> None:
    stack = QUndoStack()
    rest = doc.state.pose
    sid = new_stroke_id()
    p1, _ = chain_pose(rig, rest, np.array([3, 4]), np.array([[1.0, 2, 0], [1, 3, 0]]))
    p2, _ = chain_pose(rig, p1, np.array([3, 4]), np.array([[1.0, 2, 0], [1, 2, 1]]))
    stack.push(SketchPoseCommand(doc, p1, limb="j3", stroke_id=sid))
    stack.push(SketchPoseCommand(doc, p2, limb="j3", stroke_id=sid, depth=True))
    assert stack.count() == 1 and stack.undoText() == "Sketch j3 (with depth)"
    assert doc.state.pose is p2
    stack.undo()
    assert doc.state.pose is rest
    stack.redo()
    assert doc.state.pose is p2


def test_view_strokes_and_foreign_depth_strokes_stay_separate(doc: Document, rig: Rig) -> None:
    stack = QUndoStack()
    rest = doc.state.pose
    a, b = new_stroke_id(), new_stroke_id()
    p1, _ = chain_pose(rig, rest, np.array([3, 4]), np.array([[1.0, 2, 0], [1, 3, 0]]))
    p2, _ = chain_pose(rig, p1, np.array([5, 6]), np.array([[-1.0, 2, 0], [-1, 3, 0]]))
    p3, _ = chain_pose(rig, p2, np.array([3, 4]), np.array([[1.0, 2, 0], [1, 2, 1]]))
    stack.push(SketchPoseCommand(doc, p1, limb="j3", stroke_id=a))
    stack.push(SketchPoseCommand(doc, p2, limb="j5", stroke_id=b))  # a second view stroke
    stack.push(SketchPoseCommand(doc, p3, limb="j3", stroke_id=a, depth=True))  # not on top
    assert stack.count() == 3
    stack.undo()
    assert doc.state.pose is p2
    stack.undo()
    assert doc.state.pose is p1


def test_a_pose_for_another_rig_is_refused(doc: Document) -> None:
    with pytest.raises(GeometryError, match="rig"):
        SketchPoseCommand(doc, Pose.identity(3), limb="j3", stroke_id=1)
    with pytest.raises(GeometryError, match="Bind Skin"):
        SketchPoseCommand(Document(), Pose.identity(7), limb="j3", stroke_id=1)


def test_release_pose_grows_into_an_arm_and_stretch_aims_at_the_stroke_end(rig: Rig) -> None:
    from app.controllers.sketch_controller import release_pose
    from geometry.sketch import limb_chains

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
    # one arm bone and a long hooked stroke: kept to length, the bone follows the hook's start;
    # stretched, it reaches the stroke's end (its length factor is the stroke's reach)
    hook = np.array([[1.0, 2, 0], [1.5, 2, 0], [1.5, 4, 0]])
    kept, _ = release_pose(rig, pose, pos, limbs, np.array([3, 4]), hook, normal=normal)
    spread, _ = release_pose(rig, pose, pos, limbs, np.array([3, 4]), hook, normal=normal,
                             stretch=True)
    d_kept = joint_positions(rig, kept)[4] - [1.0, 2, 0]
    d_spread = joint_positions(rig, spread)[4] - [1.0, 2, 0]
    assert np.linalg.norm(d_kept) == pytest.approx(1.0) and not kept.is_stretched
    np.testing.assert_allclose(d_kept, [0.5, np.sqrt(0.75), 0], atol=1e-9)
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
