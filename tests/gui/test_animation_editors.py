"""The Graph Editor and Dope Sheet docks and the action selector in the window (real mouse and
key events): a handle drag shapes the in-between, key moves reach the timeline and the exported
glTF, and the actions switch and rename through the selector, each one undo step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtTest import QTest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation, Slerp

from geometry.fcurve import BEZIER
from geometry.io.gltf_skin import read_gltf_rig
from geometry.rig import Pose
from tests.gui.harness import activate, settle


@pytest.fixture(scope="module")
def human(shared_data: Path):
    return read_gltf_rig(shared_data / "gltf" / "m2m_human_male.glb")


@pytest.fixture
def keyed(make_window, human, qtbot):
    """The rigged human keyed at frames 1, 11 and 31 (the left arm moves), frame 1, clean
    stack."""
    w = make_window()
    mesh, rig = human
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    activate(qtbot, w)
    for frame, (up, low) in zip((1, 11, 31), ((0.0, 0.0), (80.0, 30.0), (-40.0, 90.0)),
                                strict=True):
        w.timeline_dock.timeline.slider.setValue(frame)
        settle(qtbot, 5)
        pose = Pose.identity(rig.n_joints)
        for name, deg in (("upperarm_l", up), ("lowerarm_l", low)):
            pose = pose.with_rotation(rig.index(name), Rotation.from_euler(
                "xz", [0.3 * deg, deg], degrees=True).as_quat())
        w.document.apply(pose=pose)
        w.viewport.setFocus()
        qtbot.keyClick(w.viewport, Qt.Key.Key_I)
    assert w.document.state.key_frames() == (1, 11, 31)
    w.undo_stack.clear()
    settle(qtbot)
    return w


def _show(w, dock, qtbot) -> None:
    dock.show()
    dock.raise_()
    settle(qtbot, 50)
    assert dock.isVisible()


def _drag(widget, a: QPoint, b: QPoint, qtbot, steps: int = 6) -> None:
    QTest.mousePress(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, a)
    for i in range(1, steps + 1):
        QTest.mouseMove(widget, a + (b - a) * (i / steps))
        qtbot.wait(5)
    QTest.mouseRelease(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, b)
    settle(qtbot)


def _same_rotation(a: np.ndarray, b: np.ndarray) -> float:
    return float(min(np.abs(a - b).max(), np.abs(a + b).max()))


def test_graph_editor_handle_drag_shapes_the_in_between_by_the_bezier_formula(keyed, qtbot):
    w = keyed
    cc = w.curves_controller
    rig = w.document.state.rig
    arm = rig.index("upperarm_l")
    w.document.select(joints=(arm,))
    assert "Graph Editor" in [a.text() for a in w.animation_controller.menu.actions()]
    _show(w, cc.graph_dock, qtbot)
    g = cc.graph
    assert list(g.curves) == ["upperarm_l"]
    names = {n.split(" (")[0] for n in g._guides}
    assert {"upperarm_l X°", "upperarm_l Z°", "Root X"} <= names
    # every guide drawn on the timing curve's own range (0 .. keys - 1), its range in its name
    top = len(w.document.state.keys) - 1
    for _xs, ys, _color in g._guides.values():
        assert ys.min() >= -1e-9 and ys.max() <= top + 1e-9
    w.timeline_dock.timeline.slider.setValue(6)
    settle(qtbot, 5)
    g.setFocus()
    qtbot.keyClick(g, Qt.Key.Key_Home)
    # the first segment Bézier: click key 0, T, Bezier
    k0 = g.curves["upperarm_l"].keys[0]
    QTest.mouseClick(g.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                     g.view_pos(k0.frame, k0.value))
    qtbot.keyClick(g, Qt.Key.Key_T)
    menu = g.menu
    qtbot.waitUntil(menu.isVisible)
    act = next(a for a in menu.actions() if a.data() == BEZIER)
    QTest.mouseClick(menu, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier,
                     menu.actionGeometry(act).center())
    settle(qtbot)
    assert w.document.state.timing[arm].keys[0].interpolation == BEZIER
    before_pose = w.document.state.pose
    before_timing = w.document.state.timing
    count = w.undo_stack.count()
    qtbot.keyClick(g, Qt.Key.Key_Home)
    k0 = g.curves["upperarm_l"].keys[0]
    start = g.view_pos(*k0.right)
    target = g.view_pos(k0.right[0] + 2.0, 0.8)
    _drag(g.viewport(), start, target, qtbot)
    assert w.undo_stack.count() == count + 1
    curve = w.document.state.timing[arm]
    a, b = curve.keys[0], curve.keys[1]
    assert a.right[1] > 0.5  # the handle went up
    ctrl = np.array([[a.frame, a.value], a.right, b.left, [b.frame, b.value]])

    def bez(t: float) -> np.ndarray:
        return ((1 - t) ** 3 * ctrl[0] + 3 * (1 - t) ** 2 * t * ctrl[1]
                + 3 * (1 - t) * t ** 2 * ctrl[2] + t ** 3 * ctrl[3])

    t = brentq(lambda t: bez(t)[0] - 6.0, 0.0, 1.0, xtol=1e-15)
    weight = bez(t)[1]
    keys = w.document.state.keys
    q0, q1 = keys[0][1].pose.rotations[arm], keys[1][1].pose.rotations[arm]
    want = Slerp([0.0, 1.0], Rotation.from_quat([q0, q1]))(weight).as_quat()
    got = w.document.state.pose.rotations[arm]
    assert _same_rotation(got, want) < 1e-9
    assert _same_rotation(got, before_pose.rotations[arm]) > 1e-3
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert w.document.state.timing == before_timing
    np.testing.assert_array_equal(w.document.state.pose.rotations, before_pose.rotations)


def test_dope_sheet_move_moves_the_key_on_the_timeline_and_in_the_gltf(keyed, qtbot, tmp_path):
    from app.core.export import export_document
    from tests.geometry.gltf_eval import GltfEval
    from widgets.dope_sheet import SUMMARY

    w = keyed
    cc = w.curves_controller
    before = tmp_path / "before.glb"
    export_document(before, w.document.state)
    _show(w, cc.sheet_dock, qtbot)
    sheet = cc.sheet
    assert set(sheet.rows) == {"upperarm_l", "lowerarm_l"}
    _drag(sheet, sheet.key_pos(SUMMARY, 11), sheet.key_pos(SUMMARY, 16), qtbot)
    assert w.document.state.key_frames() == (1, 16, 31)
    assert w.timeline_dock.timeline.key_track.keys == (1, 16, 31)
    assert w.document.state.timing == ()  # still the easings' curves
    assert w.undo_stack.count() == 1
    after = tmp_path / "after.glb"
    export_document(after, w.document.state)
    node = GltfEval(before).g.nodes
    arm_node = next(i for i, n in enumerate(node) if n.name == "upperarm_l")
    fps = w.document.state.timeline.fps

    def arm_rotation(path: Path) -> tuple[np.ndarray, np.ndarray]:
        ((times, values),) = [(t, v) for n, t, v in GltfEval(path).channels("rotation")
                              if n == arm_node]
        return times, values

    _, r0 = arm_rotation(before)
    t1, r1 = arm_rotation(after)
    tl = w.document.state.timeline
    np.testing.assert_allclose(t1, np.arange(tl.end - tl.start + 1) / fps, atol=1e-6)
    # key-pose 11's rotation is at frame 16 now (sample 15), and no longer at sample 10
    assert _same_rotation(r1[15], r0[10]) < 1e-6
    assert _same_rotation(r1[10], r0[10]) > 1e-3
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert w.timeline_dock.timeline.key_track.keys == (1, 11, 31)


def test_action_selector_new_switch_rename_with_undo(keyed, qtbot):
    w = keyed
    cc = w.curves_controller
    _show(w, cc.sheet_dock, qtbot)
    bar = cc.action_bar
    QTest.mouseClick(bar.buttons["New"], Qt.MouseButton.LeftButton)
    settle(qtbot)
    assert w.document.state.actions.active == "Action"
    assert w.timeline_dock.timeline.key_track.keys == ()
    assert [bar.combo.itemText(i) for i in range(bar.combo.count())] == ["Animation", "Action"]
    # switch back with the combo box, by keys
    bar.combo.setFocus()
    qtbot.keyClick(bar.combo, Qt.Key.Key_Up)
    settle(qtbot)
    assert w.document.state.actions.active == "Animation"
    assert w.timeline_dock.timeline.key_track.keys == (1, 11, 31)
    QTest.mouseClick(bar.buttons["Rename"], Qt.MouseButton.LeftButton)
    dlg = cc.rename_dialog
    qtbot.waitUntil(dlg.isVisible)
    qtbot.keyClick(dlg, Qt.Key.Key_A, Qt.KeyboardModifier.ControlModifier)
    qtbot.keyClicks(dlg.focusWidget(), "Walk")
    qtbot.keyClick(dlg.focusWidget(), Qt.Key.Key_Return)
    settle(qtbot)
    assert w.document.state.actions.active == "Walk"
    assert bar.combo.currentText() == "Walk"
    assert w.undo_stack.count() == 3
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert w.document.state.actions.active == "Animation" and bar.combo.currentText() == "Animation"
    qtbot.keyClick(w.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert w.document.state.actions.active == "Action"
    assert w.timeline_dock.timeline.key_track.keys == ()


def test_a_dragged_trail_point_keys_the_pose_that_reaches_it(keyed, qtbot):
    from geometry.rig import forward_kinematics
    from tests.gui.test_pose_tools import drag, look

    w = keyed
    rig = w.document.state.rig
    hand, elbow, shoulder = (rig.index(n) for n in ("hand_l", "lowerarm_l", "upperarm_l"))
    w.document.select(joints=(hand,))
    cam = look(w, distance=3.0, height=1.3)
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_T, Qt.KeyboardModifier.AltModifier)
    settle(qtbot)
    assert w.document.view_options.motion_trail
    trail = w.animation_controller.joint_trail(hand)
    px = cam.project(trail[[5]])[0]  # frame 6
    path = [px + k * np.array([-3.0, -4.0]) for k in range(7)]
    drag(qtbot, w.viewport.plotter, path)
    settle(qtbot)
    _, _, forward = cam.frame()
    target = cam.unproject_to_plane(np.round(path[-1])[None], point=trail[5], normal=forward)[0]
    s = w.document.state
    assert s.key_frames() == (1, 6, 11, 31) and w.undo_stack.count() == 1
    p = forward_kinematics(rig, dict(s.keys)[6].pose)[:, :3, 3]
    p0 = forward_kinematics(rig, Pose.identity(rig.n_joints))[:, :3, 3]
    limb = float(np.linalg.norm(p0[elbow] - p0[shoulder]) + np.linalg.norm(p0[hand] - p0[elbow]))
    assert np.linalg.norm(trail[5] - target) > 0.05 * limb  # it moved
    assert np.linalg.norm(p[hand] - target) < 0.005 * limb
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert w.timeline_dock.timeline.key_track.keys == (1, 11, 31)


def test_a_root_path_drawn_on_the_ground_moves_the_root_its_length(keyed, qtbot):
    from geometry.root_path import path_length
    from tests.gui.test_pose_tools import drag, look

    w = keyed
    cc = w.curves_controller
    cam = look(w, elevation=35.0, distance=5.0, height=0.5)
    cc.act_root_path.trigger()
    assert cc.path_capture.isVisible()
    c = np.array([cam.width / 2, cam.height * 0.75])
    pixels = [c + np.array([-200.0 + 40.0 * k, -30.0 * np.sin(k / 3.0)]) for k in range(11)]
    drag(qtbot, cc.path_capture, pixels)
    settle(qtbot)
    assert not cc.act_root_path.isChecked()
    up, height = np.array([0.0, 1.0, 0.0]), float(w.document.state.mesh.vertices[:, 1].min())
    ground = cam.unproject_to_plane(np.round(pixels), point=up * height, normal=up)
    length = path_length(ground)
    s = w.document.state
    t = s.timeline
    assert s.key_frames() == tuple(range(t.start, t.end + 1)) and w.undo_stack.count() == 1
    roots = np.array([k.pose.translation for _, k in s.keys])
    walked = float(np.linalg.norm(np.diff(roots, axis=0), axis=1).sum())
    assert abs(walked - length) < 0.01 * length and length > 0.5
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    settle(qtbot)
    assert w.document.state.key_frames() == (1, 11, 31)


def test_the_graph_editor_shows_a_stretched_bones_length_as_a_guide(keyed, qtbot):
    from dataclasses import replace as dc_replace

    w = keyed
    d = w.document
    arm = d.state.rig.index("upperarm_l")
    (f0, k0), (f1, k1), rest = d.state.keys[0], d.state.keys[1], d.state.keys[2:]
    stretch = np.ones(d.state.rig.n_joints)
    stretch[arm] = 1.5
    longer = dc_replace(k1, pose=dc_replace(k1.pose, stretch=stretch))
    d.apply(keys=((f0, k0), (f1, longer), *rest))
    d.select(joints=(arm,))
    _show(w, w.curves_controller.graph_dock, qtbot)
    guides = w.curves_controller.graph._guides
    name = next(n for n in guides if n.startswith("upperarm_l stretch"))
    assert name == "upperarm_l stretch (1..1.5×)"
    frames, ys, _color = guides[name]
    top = len(d.state.keys) - 1
    assert ys.min() == pytest.approx(0.0) and ys.max() == pytest.approx(top)
    assert ys[list(frames).index(float(f1))] == pytest.approx(top)  # the stretched key
    # a bone at its own length has no stretch guide
    assert not any(n.startswith("lowerarm_l stretch") for n in guides)
