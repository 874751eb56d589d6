"""Sketch-pose undo commands on a Document and QUndoStack, on a small T-shaped rig (the poses
come from :func:`geometry.posing.chain_pose`, tested in tests/geometry/test_posing.py)."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack

from app.commands.sketch_commands import SketchPoseCommand, new_stroke_id
from app.document.document import Document, DocumentState
from geometry.errors import GeometryError
from geometry.posing import chain_pose
from geometry.rig import Pose, Rig
from tests.rigs import t_rig


@pytest.fixture
def rig() -> Rig:
    return t_rig()


@pytest.fixture
def doc(rig: Rig) -> Document:
    return Document(DocumentState(rig=rig, pose=Pose.identity(rig.n_joints)))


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
