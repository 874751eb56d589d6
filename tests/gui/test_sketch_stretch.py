"""Sketch posing with Stretch Limbs on, through the real window: a stroke longer than the limb
makes its bones longer, Ctrl+Z gives the old lengths back, Reset Stretch gives the rest lengths.

The character is Quaternius' male mannequin with its artist rig (shared data, CC0).
"""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt

from tests.gui.harness import settle
from tests.gui.test_sketch_posing import (
    ARM,
    LEFT,
    TOLERANCE,
    draw,
    human,  # noqa: F401 - the fixture
    joints,
    limb_length,
    look,
    positions,
    screen_path,
)


def bone_lengths(p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.diff(p, axis=0), axis=1)


def long_stroke(window, chain: np.ndarray, factor: float, turn_deg: float) -> np.ndarray:
    """A straight 3D stroke in the view plane from the chain's start, ``factor`` x its length."""
    cam = window.viewport.camera_state()
    right, up, _ = cam.frame()
    pos = positions(window)[chain]
    a = np.radians(turn_deg)
    end = pos[0] + factor * limb_length(pos) * (np.cos(a) * right + np.sin(a) * up)
    return np.array([pos[0], end])


@pytest.fixture
def stretching(human, qtbot):  # noqa: F811 - the imported fixture
    human.sketch_controller.act_stretch.setChecked(True)
    settle(qtbot)
    return human


def test_a_long_stroke_stretches_the_arm_and_ctrl_z_restores_its_lengths(
    stretching, qtbot
) -> None:
    w = stretching
    cam = look(w, elevation=10.0, azimuth=15.0)
    chain = joints(w, ARM)
    before_pose = w.document.state.pose
    before = positions(w)[chain]
    size = limb_length(before)
    stroke = long_stroke(w, chain, 1.5, 50.0)
    path = screen_path(cam, stroke)
    sc = w.sketch_controller
    overlay = w.viewport.strokes
    draw(qtbot, overlay, path, release=False)
    # the preview already ends at the stroke's end, not at the arm's length
    assert sc.guides.end_point is not None
    assert np.linalg.norm(sc.guides.end_point - cam.project(stroke[-1:])[0]) < 4.0
    qtbot.mouseRelease(overlay, LEFT, pos=QPoint(*path[-1]))
    got = positions(w)[chain]
    err = np.linalg.norm(got[-1] - stroke[-1]) / size
    assert err < TOLERANCE, f"the hand is {err:.2%} of the arm's length from the stroke's end"
    # every bone took about the stroke's factor (joints spread at the same arc fractions)
    ratio = bone_lengths(got) / bone_lengths(before)
    np.testing.assert_allclose(ratio, 1.5, rtol=0.03)
    pose = w.document.state.pose
    rig = w.document.state.rig
    np.testing.assert_allclose(pose.stretch[chain[1:]], ratio, rtol=1e-9)
    off = np.setdiff1d(np.arange(rig.n_joints), chain[1:])
    assert np.all(pose.stretch[off] == 1.0)  # nothing else got longer
    assert w.undo_stack.count() == 1 and w.undo_stack.undoText() == "Sketch upperarm_l"
    assert sc.last_message.startswith("Stretched upperarm_l by 1.5")
    # Ctrl+Z gives the old pose back, bone lengths bit for bit
    w.activateWindow()
    overlay.setFocus()
    settle(qtbot)
    qtbot.keyClick(overlay, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert w.undo_stack.index() == 0
    assert w.document.state.pose is before_pose
    np.testing.assert_array_equal(bone_lengths(positions(w)[chain]), bone_lengths(before))


def test_without_stretch_the_same_stroke_keeps_lengths(human, qtbot) -> None:  # noqa: F811
    cam = look(human, elevation=10.0, azimuth=15.0)
    chain = joints(human, ARM)
    before = positions(human)[chain]
    stroke = long_stroke(human, chain, 1.5, 50.0)
    draw(qtbot, human.viewport.strokes, screen_path(cam, stroke))
    got = positions(human)[chain]
    np.testing.assert_allclose(bone_lengths(got), bone_lengths(before), rtol=1e-9)
    assert not human.document.state.pose.is_stretched
    assert human.sketch_controller.last_message.startswith("Posed upperarm_l")


def test_reset_stretch_gives_the_selected_limb_its_rest_length(stretching, qtbot) -> None:
    w = stretching
    cam = look(w, elevation=10.0, azimuth=15.0)
    chain = joints(w, ARM)
    rest = positions(w)
    draw(qtbot, w.viewport.strokes, screen_path(cam, long_stroke(w, chain, 0.6, -30.0)))
    stretched = w.document.state.pose
    assert stretched.stretch[chain[1:]].max() < 0.7  # a short stroke shortens the arm
    sc = w.sketch_controller
    act = sc.act_reset_stretch
    assert act in w.menuBar().actions()[[a.text() for a in w.menuBar().actions()].index(
        "&Mode")].menu().actions()
    w.posing_controller.select_joint(int(chain[1]))
    act.trigger()
    pose = w.document.state.pose
    assert not pose.is_stretched
    np.testing.assert_array_equal(pose.rotations, stretched.rotations)  # the turn stays
    np.testing.assert_allclose(bone_lengths(positions(w)[chain]), bone_lengths(rest[chain]),
                               rtol=1e-12)
    assert w.undo_stack.count() == 2 and w.undo_stack.undoText() == "Reset stretch of clavicle_l"
    act.trigger()  # nothing left to reset: no empty undo step, and the status bar says so
    assert w.undo_stack.count() == 2 and "nothing to reset" in sc.last_message
    w.undo_stack.undo()
    assert w.document.state.pose is stretched
    w.posing_controller.select_joint(None)
    act.trigger()  # no bone selected: every bone
    assert w.undo_stack.undoText() == "Reset stretch" and not w.document.state.pose.is_stretched


def test_the_rig_dock_shows_the_selected_bones_stretch_and_resets_it(stretching, qtbot) -> None:
    w = stretching
    cam = look(w, elevation=10.0, azimuth=15.0)
    chain = joints(w, ARM)
    panel = w.rig_panel
    w.posing_controller.select_joint(int(chain[2]))
    assert panel.stretch_label.text() == "1.00×"
    draw(qtbot, w.viewport.strokes, screen_path(cam, long_stroke(w, chain, 1.4, 70.0)))
    factor = float(w.document.state.pose.stretch[chain[2]])
    assert factor > 1.3
    assert panel.stretch_label.text() == f"{factor:.2f}×"  # follows the pose, no reselect
    w.posing_controller.select_joint(0)
    assert panel.stretch_label.text() == "1.00×"
    w.posing_controller.select_joint(int(chain[2]))
    qtbot.mouseClick(panel.reset_stretch_button, LEFT)
    assert not w.document.state.pose.is_stretched and panel.stretch_label.text() == "1.00×"
    assert w.undo_stack.undoText() == "Reset stretch of clavicle_l"
