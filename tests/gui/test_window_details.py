"""Details of the window a first-time user meets: status messages, pivots, traces, FK angles,
Mesh > Repair and Help.

The rigged character is the demo (resources/demo) with its extracted skeleton, bound the way
Rig > Bind Skin binds it.
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QAction, QFontMetrics, QKeySequence, QTextDocument
from PySide6.QtWidgets import QLabel
from scipy.spatial.transform import Rotation

from app.commands.rig_commands import BindSkinCommand, ExtractSkeletonCommand
from app.main_window import Mode
from geometry.binding import bind_skin_result
from geometry.bones import rig_from_skeleton
from geometry.rig import Pose, forward_kinematics
from geometry.skeleton import extract_skeleton
from geometry.sketch import project_to_ground
from tests.gui.harness import activate, grab, prepared, settle

LEFT = Qt.MouseButton.LeftButton
CTRL = Qt.KeyboardModifier.ControlModifier
SHIFT = Qt.KeyboardModifier.ShiftModifier
ORANGE = np.array([255, 136, 0])  # widgets/stroke_capture.py STROKE_COLOR


@pytest.fixture(scope="module")
def demo_rig(demo_loaded):
    """The demo's extracted skeleton and its bound rig (computed once)."""
    mesh = demo_loaded.mesh
    skeleton = extract_skeleton(mesh)
    rig = rig_from_skeleton(skeleton)
    return skeleton, rig.with_weights(bind_skin_result(mesh, rig).weights)


@pytest.fixture
def rigged(window, demo_rig, qtbot):
    """The demo in the window with its skeleton and rig, empty undo stack, navigate mode."""
    skeleton, rig = demo_rig
    window.undo_stack.push(ExtractSkeletonCommand(window.document, skeleton))
    window.undo_stack.push(BindSkinCommand(window.document, rig))
    prepared(qtbot, window)
    window.undo_stack.clear()
    window.sketch_controller.cursor_to_shadow = False
    settle(qtbot)
    return window


def positions(window) -> np.ndarray:
    s = window.document.state
    return forward_kinematics(s.rig, s.pose or Pose.identity(s.rig.n_joints))[:, :3, 3]


def leg(window) -> np.ndarray:
    rig = window.document.state.rig
    return np.array([j for j, n in enumerate(rig.names) if n.startswith("leg_r_")])


def stroke_from(window, start: np.ndarray, *, modifiers=Qt.KeyboardModifier.NoModifier,
                qtbot) -> str:
    """A 120-pixel stroke from ``start`` (pixels) to the right and a little down; returns the
    status message shown at the press."""
    overlay = window.viewport.strokes
    x0, y0 = (round(float(v)) for v in start)
    qtbot.mouseMove(overlay, pos=QPoint(x0, y0))
    qtbot.mousePress(overlay, LEFT, modifiers, QPoint(x0, y0))
    at_press = window.statusBar().currentMessage()
    for k in range(1, 25):
        qtbot.mouseMove(overlay, pos=QPoint(x0 + 5 * k, y0 + 2 * k))
    qtbot.mouseRelease(overlay, LEFT, modifiers, QPoint(x0 + 120, y0 + 48))
    settle(qtbot)
    return at_press


def orange_pixels(window) -> int:
    img = grab(window.viewport).astype(int)
    return int((np.abs(img - ORANGE).max(axis=2) <= 12).sum())


# -- status messages ------------------------------------------------------------------------------
def test_a_long_status_message_is_shown_whole_beside_the_mesh_statistics(rigged, qtbot) -> None:
    w = rigged
    w.statusBar().showMessage("Opened", 4000)
    settle(qtbot, 60)
    view_size = w.viewport.size()
    message = ("Posed leg_r_0 (6 bones). Draw along its shadow on the ground to set its depth, "
               "or Ctrl+Z to undo.")
    w.statusBar().showMessage(message, 4000)
    settle(qtbot, 60)
    # the bar has room for it already: the 3D view above does not move under the pointer
    assert w.viewport.size() == view_size
    sb = w.statusBar()
    label = getattr(w, "status_message", None)
    if label is None:  # QStatusBar's own message: one line left of the permanent widgets
        left = min(c.x() for c in sb.findChildren(QLabel) if c.isVisible() and c.text())
        fm = QFontMetrics(sb.font())
        assert fm.horizontalAdvance(sb.currentMessage()) <= left - 8, "message cut off"
    assert label.text() == message
    assert label.isVisible()
    fm = QFontMetrics(label.font())
    rect = label.contentsRect()
    # whole: the text laid out in the label's width (wrapping where needed) fits its height
    need = fm.boundingRect(rect.adjusted(0, 0, 0, 10000), int(Qt.TextFlag.TextWordWrap), message)
    assert need.width() <= rect.width() and need.height() <= rect.height()
    # the permanent labels leave the message most of the bar, and keep their full text on hover
    assert label.width() >= 0.5 * sb.width()
    assert "vertices" in w.counts_label.toolTip()
    w.statusBar().clearMessage()
    settle(qtbot)
    assert label.text() == ""
    # a message longer than the bar's two lines keeps the view's size too: it ends with "…"
    # and the whole text is on hover
    long_message = " ".join([message] * 4)
    w.statusBar().showMessage(long_message, 4000)
    settle(qtbot, 60)
    assert w.viewport.size() == view_size
    assert label.text().endswith(" …") and long_message.startswith(label.text()[:-2])
    assert label.toolTip() == long_message == label.message
    need = fm.boundingRect(label.contentsRect().adjusted(0, 0, 0, 10000),
                           int(Qt.TextFlag.TextWordWrap), label.text())
    assert need.height() <= label.contentsRect().height()


# -- the joint a stroke pivots at -----------------------------------------------------------------
def bend_deg(p: np.ndarray) -> np.ndarray:
    """Angles (degrees) between consecutive bones of a joint chain ``p`` (k, 3)."""
    d = np.diff(p, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", d[:-1], d[1:]), -1, 1)))


def test_a_stroke_from_mid_thigh_pivots_at_the_hip_and_shift_picks_the_sub_joint(
        rigged, qtbot) -> None:
    w = rigged
    w.set_mode(Mode.SKETCH)
    settle(qtbot)
    rig = w.document.state.rig
    chain = leg(w)  # leg_r_0 (hip) .. leg_r_3 (knee, a skeleton node) .. leg_r_tip
    assert [rig.names[j] for j in chain[[0, 3]]] == ["leg_r_0", "leg_r_3"]
    cam = w.viewport.camera_state()
    px = cam.project(positions(w)[chain])
    mid_thigh = px[1] + 0.7 * (px[2] - px[1])  # on the second bone, nearest the sub-joint leg_r_2
    at_press = stroke_from(w, mid_thigh, qtbot=qtbot)
    assert at_press.startswith("Pivot: leg_r_0; hold Shift")
    assert w.sketch_controller.last_message.startswith("Posed leg_r_0 ")
    thigh = positions(w)[chain[:4]]
    # the thigh follows the straight stroke in one piece: no kink at its sub-joints
    assert bend_deg(thigh).max() < 8.0
    rot = Rotation.from_quat(w.document.state.pose.rotations[chain[0]]).magnitude()
    assert np.degrees(rot) > 30.0
    # Shift at the press pivots at the sub-joint nearest it; the joints above it stay put
    w.undo_stack.undo()
    settle(qtbot)
    at_press = stroke_from(w, mid_thigh, modifiers=SHIFT, qtbot=qtbot)
    assert at_press.startswith("Pivot: leg_r_2, the joint nearest")
    rots = Rotation.from_quat(w.document.state.pose.rotations[chain[:3]]).magnitude()
    np.testing.assert_allclose(rots[:2], 0.0, atol=1e-9)
    assert np.degrees(rots[2]) > 30.0


# -- the stroke's trace ---------------------------------------------------------------------------
def test_undo_of_a_stroke_clears_its_trace(rigged, qtbot) -> None:
    w = rigged
    w.set_mode(Mode.SKETCH)
    settle(qtbot)
    cam = w.viewport.camera_state()
    chain = leg(w)
    start = cam.project(positions(w)[chain[:2]]).mean(axis=0)
    stroke_from(w, start, qtbot=qtbot)
    assert w.undo_stack.count() == 1
    assert w.viewport.strokes.shown_points() is not None
    assert orange_pixels(w) > 50
    activate(qtbot, w)
    qtbot.keyClick(w.viewport.strokes, Qt.Key.Key_Z, CTRL)
    settle(qtbot)
    assert w.undo_stack.index() == 0
    assert w.viewport.strokes.shown_points() is None
    assert orange_pixels(w) == 0


def test_the_shadow_follows_a_resized_view(rigged, qtbot) -> None:
    w = rigged
    w.set_mode(Mode.SKETCH)
    settle(qtbot)
    sc = w.sketch_controller
    chain = leg(w)
    stroke_from(w, w.viewport.camera_state().project(positions(w)[chain[:2]]).mean(axis=0),
                qtbot=qtbot)
    before = sc.shadow_pixels.copy()
    w.resize(960, 700)
    settle(qtbot, 60)
    up, height = sc._ground()
    ground = project_to_ground(positions(w)[chain], up=up, height=height)
    expected = w.viewport.camera_state().project(ground)
    assert np.abs(sc.shadow_pixels - before).max() > 5
    np.testing.assert_allclose(sc.shadow_pixels, expected, atol=1e-6)


# -- FK angles ------------------------------------------------------------------------------------
def test_fk_spin_boxes_show_degrees_and_a_typed_angle_is_one_undo_step(rigged, qtbot) -> None:
    w = rigged
    panel = w.rig_panel
    panel.show()
    chain = leg(w)
    panel.bone_list.setCurrentRow(int(chain[0]))
    settle(qtbot)
    spins = panel.rotation_spins
    assert [s.suffix() for s in spins] == ["°"] * 3
    # a slider drag shows its angle in the spin box beside it
    panel.rotation_sliders[0].setValue(25)
    assert spins[0].value() == pytest.approx(25.0)
    count = w.undo_stack.count()
    # typing an angle: one undo step per value, not merged with the drag before
    for value, z in (("-37.5", -37.5), ("12", 12.0)):
        spins[2].setFocus()
        spins[2].selectAll()
        qtbot.keyClicks(spins[2], value)
        qtbot.keyClick(spins[2], Qt.Key.Key_Return)
        settle(qtbot)
        q = w.document.state.pose.rotations[int(chain[0])]
        assert Rotation.from_quat(q).as_euler("xyz", degrees=True)[2] == pytest.approx(z)
        assert panel.rotation_sliders[2].value() == round(z)
    assert w.undo_stack.count() == count + 2
    w.undo_stack.undo()
    settle(qtbot)
    assert spins[2].value() == pytest.approx(-37.5)
    assert spins[0].value() == pytest.approx(25.0)


# -- Mesh > Repair --------------------------------------------------------------------------------
def test_mesh_repair_welds_a_rigged_gltfs_seams_as_one_undo_step(make_window, shared_data,
                                                                  qtbot) -> None:
    w = make_window()
    assert w.binding_controller.import_rigged(shared_data / "gltf" / "m2m_fox.glb")
    w.undo_stack.clear()
    before = w.document.state
    assert before.mesh.n_vertices == 1250
    w.act_repair.trigger()
    settle(qtbot)
    s = w.document.state
    # the glTF's 417 split-seam vertices are welded; the weights follow their vertices
    assert s.mesh.n_vertices == 1250 - 417
    assert w.undo_stack.count() == 1 and w.undo_stack.undoText() == "Repair mesh"
    assert s.rig.weights.shape == (833, before.rig.n_joints)
    np.testing.assert_allclose(s.rig.weights.sum(axis=1), 1.0, atol=1e-9)
    assert w.info_box is not None and "welded 417 duplicate vertices" in w.info_box.text()
    assert "welded 417" in w.status_message.message
    assert "welded 417 duplicate vertices" in w.counts_label.toolTip()
    assert w.viewport.mesh_data.n_points == 833
    w.info_box.done(0)
    # again: nothing to repair, nothing pushed, the same mesh
    w.act_repair.trigger()
    settle(qtbot)
    assert w.undo_stack.count() == 1 and w.document.state.mesh is s.mesh
    assert w.info_box.text().startswith("Nothing to repair")
    w.info_box.done(0)
    w.undo_stack.undo()
    settle(qtbot)
    assert w.document.state.mesh is before.mesh and w.document.state.rig is before.rig
    assert w.viewport.mesh_data.n_points == 1250


def test_mesh_repair_of_the_demo_says_there_is_nothing_to_repair(window, qtbot) -> None:
    mesh = window.document.state.mesh
    window.act_repair.trigger()
    settle(qtbot)
    assert window.document.state.mesh is mesh and window.undo_stack.count() == 0
    assert window.info_box.text().startswith("Nothing to repair")
    window.info_box.done(0)


# -- Help -----------------------------------------------------------------------------------------
def test_f1_opens_the_keys_and_mouse_reference_made_from_every_shortcut(rigged, qtbot) -> None:
    w = rigged
    activate(qtbot, w)
    qtbot.keyClick(w, Qt.Key.Key_F1)
    qtbot.waitUntil(lambda: w.help_dialog is not None and w.help_dialog.isVisible(), timeout=3000)
    dialog = w.help_dialog
    assert dialog.tabs.currentWidget() is dialog.keys_view
    text = dialog.keys_view.toPlainText()
    bound = [(a.text(), s.toString(QKeySequence.SequenceFormat.NativeText))
             for a in w.findChildren(QAction) for s in a.shortcuts() if not s.isEmpty()]
    assert len(bound) > 40
    cells = text.splitlines()  # a table's plain text: one cell a line, keys then command
    for name, keys in bound:
        label = name.replace("&", "")
        assert any(keys in k and c == label for k, c in pairwise(cells)), (label, keys)
    for gesture in ("left-drag", "middle-drag", "wheel", "Shift held at the press", "Esc"):
        assert gesture in text
    dialog.close()


def test_help_walkthrough_is_the_readmes(window, qtbot) -> None:
    import resources

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    expected = QTextDocument()
    expected.setMarkdown(resources.readme_sections(readme))
    window.act_help_walkthrough.trigger()
    dialog = window.help_dialog
    assert dialog.isVisible() and dialog.tabs.currentWidget() is dialog.walkthrough_view
    shown = dialog.walkthrough_view.toPlainText()
    assert "Pose your first character" in shown and "Animate it" in shown
    # python -m resources writes the bundled copy from README.md
    assert shown == expected.toPlainText()
    dialog.close()
