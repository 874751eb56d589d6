"""Key-pose undo commands: insert, replace, delete, move, easing, paste, import, on one stack."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack
from scipy.spatial.transform import Rotation

from app.commands.key_commands import (
    DeleteKeyCommand,
    InsertKeyCommand,
    MoveKeyCommand,
    PastePoseCommand,
    ReplaceKeysCommand,
    SetKeyEasingCommand,
    key_at,
    next_key,
    previous_key,
)
from app.document.document import DEFAULT_EASING, Document, DocumentState, KeyPose, Timeline
from geometry.easing import EasingError
from geometry.rig import Pose


def _pose(deg: float, joints: int = 3) -> Pose:
    q = np.tile(Rotation.from_euler("z", deg, degrees=True).as_quat(), (joints, 1))
    return Pose(q, np.array([deg / 100.0, 0.0, 0.0]))


def _frames(doc: Document) -> list[int]:
    return [f for f, _ in doc.state.keys]


@pytest.fixture
def doc_stack(qapp) -> tuple[Document, QUndoStack]:
    return Document(DocumentState(pose=_pose(0.0), timeline=Timeline(1, 50, 24.0, 1))), QUndoStack()


def test_insert_replace_delete_undo_redo(doc_stack) -> None:
    doc, stack = doc_stack
    stack.push(InsertKeyCommand(doc, 10, _pose(10.0)))
    stack.push(InsertKeyCommand(doc, 1, _pose(1.0)))
    stack.push(InsertKeyCommand(doc, 30, _pose(30.0), "LINEAR"))
    assert _frames(doc) == [1, 10, 30]  # sorted whatever the order of insertion
    assert key_at(doc.state.keys, 10).easing == DEFAULT_EASING == "SINE_IN_OUT"
    assert key_at(doc.state.keys, 30).easing == "LINEAR"
    # inserting where a key is replaces its pose and keeps its easing
    stack.push(InsertKeyCommand(doc, 30, _pose(45.0)))
    assert _frames(doc) == [1, 10, 30] and stack.undoText() == "Replace key at frame 30"
    assert key_at(doc.state.keys, 30).pose.equals(_pose(45.0))
    assert key_at(doc.state.keys, 30).easing == "LINEAR"
    stack.push(DeleteKeyCommand(doc, 10))
    assert _frames(doc) == [1, 30]
    stack.undo()
    assert _frames(doc) == [1, 10, 30] and key_at(doc.state.keys, 10).pose.equals(_pose(10.0))
    stack.undo()
    assert key_at(doc.state.keys, 30).pose.equals(_pose(30.0))
    stack.undo(), stack.undo(), stack.undo()
    assert doc.state.keys == ()
    for _ in range(5):
        stack.redo()
    assert _frames(doc) == [1, 30]
    with pytest.raises(ValueError, match="no key at frame 7"):
        DeleteKeyCommand(doc, 7)


def test_undo_touches_only_the_keys_not_the_current_frame(doc_stack) -> None:
    doc, stack = doc_stack
    stack.push(InsertKeyCommand(doc, 1, _pose(5.0)))
    doc.apply(timeline=replace(doc.state.timeline, current=40), pose=_pose(20.0))  # navigation
    stack.undo()
    assert doc.state.keys == () and doc.state.timeline.current == 40
    assert doc.state.pose.equals(_pose(20.0))


def test_move_key_replaces_a_key_at_the_target_and_undoes(doc_stack) -> None:
    doc, stack = doc_stack
    for f in (1, 10, 20):
        stack.push(InsertKeyCommand(doc, f, _pose(float(f))))
    stack.push(MoveKeyCommand(doc, 10, 15))
    assert _frames(doc) == [1, 15, 20]
    assert key_at(doc.state.keys, 15).pose.equals(_pose(10.0))
    stack.push(MoveKeyCommand(doc, 15, 20))  # onto another key: that key is replaced
    assert _frames(doc) == [1, 20] and key_at(doc.state.keys, 20).pose.equals(_pose(10.0))
    stack.undo()
    assert _frames(doc) == [1, 15, 20] and key_at(doc.state.keys, 20).pose.equals(_pose(20.0))
    stack.undo()
    assert _frames(doc) == [1, 10, 20]
    stack.redo()
    assert _frames(doc) == [1, 15, 20]


def test_easing_and_paste(doc_stack) -> None:
    doc, stack = doc_stack
    stack.push(InsertKeyCommand(doc, 1, _pose(1.0)))
    stack.push(SetKeyEasingCommand(doc, 1, "EXPO_OUT"))
    assert key_at(doc.state.keys, 1).easing == "EXPO_OUT"
    with pytest.raises(EasingError, match="unknown easing"):
        SetKeyEasingCommand(doc, 1, "BOUNCE")
    # pasting onto a keyed frame sets the pose and that key; elsewhere only the pose
    stack.push(PastePoseCommand(doc, _pose(77.0), 1))
    assert doc.state.pose.equals(_pose(77.0))
    assert key_at(doc.state.keys, 1).pose.equals(_pose(77.0))
    assert key_at(doc.state.keys, 1).easing == "EXPO_OUT"
    stack.push(PastePoseCommand(doc, _pose(88.0), 5))
    assert _frames(doc) == [1] and doc.state.pose.equals(_pose(88.0))
    stack.undo()
    assert doc.state.pose.equals(_pose(77.0))
    stack.undo()
    assert doc.state.pose.equals(_pose(0.0)) and key_at(doc.state.keys, 1).pose.equals(_pose(1.0))
    stack.undo()
    assert key_at(doc.state.keys, 1).easing == DEFAULT_EASING


def test_replace_keys_grows_the_range_and_undoes_in_one_step(doc_stack) -> None:
    doc, stack = doc_stack
    stack.push(InsertKeyCommand(doc, 3, _pose(3.0)))
    before = doc.state.keys
    imported = tuple((f, KeyPose(_pose(float(f)), "LINEAR")) for f in (80, 1, 40))
    stack.push(ReplaceKeysCommand(doc, imported, "Import motion"))
    assert _frames(doc) == [1, 40, 80]
    assert (doc.state.timeline.start, doc.state.timeline.end) == (1, 80)
    stack.undo()
    assert doc.state.keys is before and doc.state.timeline.end == 50


def test_previous_and_next_key() -> None:
    keys = tuple((f, KeyPose(_pose(0.0))) for f in (5, 10, 20))
    assert [previous_key(keys, f) for f in (1, 5, 6, 10, 25)] == [None, None, 5, 5, 20]
    assert [next_key(keys, f) for f in (1, 5, 6, 20, 25)] == [5, 10, 10, None, None]


def test_keys_and_pastes_keep_bone_stretch(doc_stack) -> None:
    doc, stack = doc_stack
    long_arm = _pose(20.0).with_stretch([1.5, 0.8], joints=[1, 2])
    stack.push(InsertKeyCommand(doc, 5, long_arm))
    stack.push(InsertKeyCommand(doc, 20, _pose(0.0)))
    stack.push(MoveKeyCommand(doc, 5, 8))
    assert key_at(doc.state.keys, 8).pose.stretch.tolist() == [1.0, 1.5, 0.8]
    stack.push(PastePoseCommand(doc, long_arm, 20))  # onto the unstretched key
    assert key_at(doc.state.keys, 20).pose.stretch.tolist() == [1.0, 1.5, 0.8]
    assert doc.state.pose.stretch.tolist() == [1.0, 1.5, 0.8]
    stack.undo()
    assert not key_at(doc.state.keys, 20).pose.is_stretched
    assert not doc.state.pose.is_stretched


def test_moving_a_key_moves_it_on_the_shaped_timing_curves(doc_stack) -> None:
    from app.core.playback import pose_at_frame
    from geometry.fcurve import timing_curve

    doc, stack = doc_stack
    keys = tuple((f, KeyPose(_pose(d))) for f, d in ((1, 0.0), (11, 40.0), (31, 80.0)))
    shaped = timing_curve([1, 11, 31], ["BEZIER", "BEZIER", "LINEAR"])
    shaped = shaped.with_handle(0, "right", (4.0, 0.6))
    doc.restore(replace(doc.state, keys=keys, timing=(shaped,) * 3))
    stack.push(MoveKeyCommand(doc, 11, 16))
    s = doc.state
    assert [f for f, _ in s.keys] == [1, 16, 31]
    assert all(list(c.frames) == [1.0, 16.0, 31.0] for c in s.timing)
    assert s.timing[0].keys[0].right == shaped.keys[0].right  # the pulled handle kept
    np.testing.assert_allclose(pose_at_frame(s.keys, s.timing, 16).rotations,
                               s.keys[1][1].pose.rotations, atol=1e-12)
    stack.undo()
    assert doc.state.timing == (shaped,) * 3
    # past another key the order changes: the easings drive again
    stack.push(MoveKeyCommand(doc, 11, 40))
    assert [f for f, _ in doc.state.keys] == [1, 31, 40] and doc.state.timing == ()
    stack.undo()
    # a key inserted or deleted: the curves no longer have a key per key-pose, and go
    stack.push(DeleteKeyCommand(doc, 11))
    assert doc.state.timing == ()
    stack.undo()
    stack.push(InsertKeyCommand(doc, 20, _pose(10.0)))
    assert doc.state.timing == ()
    stack.undo()
    assert doc.state.timing == (shaped,) * 3
