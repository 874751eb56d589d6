"""The posing tools' commands on a Document and QUndoStack: a drag's updates merge into one step,
pins are held unless their own limb is posed, X-Mirror turns the pair, rebinding drops pins."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack

from app.commands.pose_commands import (
    PoseEditCommand,
    SetPinsCommand,
    constrained,
    new_pose_drag_id,
)
from app.commands.rig_commands import BindSkinCommand, RotateBoneCommand
from app.document.document import Document, DocumentState
from geometry.errors import GeometryError
from geometry.rig import (
    Pose,
    Rig,
    forward_kinematics,
    frames_from_positions,
    quat_from_euler_degrees,
)


def _biped() -> Rig:
    """Hips (root) with a spine and two three-joint legs, named by side."""
    pos = np.array([[0, 1, 0], [0, 1.5, 0], [0.2, 1, 0], [0.2, 0.5, 0.05], [0.2, 0, 0],
                    [-0.2, 1, 0], [-0.2, 0.5, 0.05], [-0.2, 0, 0]], float)
    parents = np.array([-1, 0, 0, 2, 3, 0, 5, 6])
    names = ("hips", "spine", "thigh_l", "calf_l", "foot_l", "thigh_r", "calf_r", "foot_r")
    return Rig(names, parents, frames_from_positions(pos))


@pytest.fixture
def doc() -> Document:
    rig = _biped()
    return Document(DocumentState(rig=rig, pose=Pose.identity(rig.n_joints)))


def positions(doc: Document) -> np.ndarray:
    return forward_kinematics(doc.state.rig, doc.state.pose)[:, :3, 3]


def test_the_updates_of_one_drag_merge_and_the_next_drag_is_a_step_of_its_own(doc) -> None:
    stack = QUndoStack()
    start = doc.state.pose
    for drag in (new_pose_drag_id(), new_pose_drag_id()):
        for k in range(1, 4):
            pose = Pose(start.rotations, [0.0, -0.01 * k, 0.0], start.stretch)
            stack.push(PoseEditCommand(doc, pose, "Move root", drag_id=drag))
    assert stack.count() == 2
    stack.undo()
    stack.undo()
    assert doc.state.pose is start
    stack.push(PoseEditCommand(doc, start, "Flip pose"))
    stack.push(PoseEditCommand(doc, start, "Flip pose"))
    assert stack.count() == 2  # no drag id: never merged


def test_pins_are_held_unless_their_own_limb_is_posed(doc) -> None:
    rig = doc.state.rig
    stack = QUndoStack()
    stack.push(SetPinsCommand(doc, [4, 7], "Pin feet"))
    before = positions(doc)
    lowered = Pose(doc.state.pose.rotations, [0.0, -0.1, 0.0], doc.state.pose.stretch)
    held = constrained(doc, doc.state.pose, lowered)
    p = forward_kinematics(rig, held)[:, :3, 3]
    np.testing.assert_allclose(p[[4, 7]], before[[4, 7]], atol=1e-9)
    assert p[0, 1] == pytest.approx(0.9)
    # turning the left thigh poses the left leg: its foot follows, the right one stays
    q = quat_from_euler_degrees(np.array([30.0, 0.0, 0.0]))
    stack.push(RotateBoneCommand(doc, 2, q))
    p = positions(doc)
    assert np.linalg.norm(p[4] - before[4]) > 0.1
    np.testing.assert_allclose(p[7], before[7], atol=1e-12)


def test_x_mirror_turns_the_pair_of_a_turned_joint(doc) -> None:
    doc.set_view_options(x_mirror=True)
    stack = QUndoStack()
    stack.push(RotateBoneCommand(doc, 2, quat_from_euler_degrees(np.array([0.0, 0.0, 25.0]))))
    p = positions(doc)
    assert np.linalg.norm(p[4] - np.array([0.2, 0.0, 0.0])) > 0.1
    np.testing.assert_allclose(p[7], p[4] * [-1.0, 1.0, 1.0], atol=1e-9)
    assert stack.count() == 1


def test_pins_out_of_the_rig_are_refused_and_a_new_binding_drops_them(doc) -> None:
    with pytest.raises(GeometryError, match="outside"):
        SetPinsCommand(doc, [8], "Pin")
    stack = QUndoStack()
    stack.push(SetPinsCommand(doc, [4], "Pin"))
    stack.push(BindSkinCommand(doc, _biped()))
    assert doc.state.pins == ()
    stack.undo()
    assert doc.state.pins == (4,)
