"""Keys on the timeline in the window: I / X / arrows / drag / Ctrl+C,V / easing menu, undo, the
eased in-between on the skinned mesh (paper III-C), and playback that drops frames."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QEvent, QPoint, Qt
from PySide6.QtGui import QHelpEvent
from PySide6.QtWidgets import QApplication, QToolTip
from scipy.spatial.transform import Rotation, Slerp

from app.commands.key_commands import key_at
from geometry.easing import ease
from geometry.io.gltf_skin import read_gltf_rig
from geometry.rig import Pose, forward_kinematics, skinning_matrices
from geometry.skinning import lbs_reference
from tests.gui.harness import activate, settle


@pytest.fixture(scope="module")
def human(shared_data: Path):
    return read_gltf_rig(shared_data / "gltf" / "m2m_human_male.glb")


@pytest.fixture
def rigged(make_window, human, qtbot):
    """A window with the rigged human (7.4k vertices, 66 joints) at rest, frame 1, clean stack."""
    w = make_window()
    mesh, rig = human
    w.document.apply(mesh=mesh, rig=rig, pose=Pose.identity(rig.n_joints))
    w.undo_stack.clear()
    settle(qtbot)
    return w


def _posed(rig, **degrees_about_z: float) -> Pose:
    pose = Pose.identity(rig.n_joints)
    for name, deg in degrees_about_z.items():
        pose = pose.with_rotation(rig.index(name), Rotation.from_euler(
            "xz", [0.3 * deg, deg], degrees=True).as_quat())
    return pose


def _scrub(w, frame: int, qtbot) -> None:
    w.timeline_dock.timeline.slider.setValue(frame)  # as a drag of the slider does
    settle(qtbot, 5)
    assert w.document.state.timeline.current == frame


def _key_three(w, qtbot) -> list[Pose]:
    rig = w.document.state.rig
    poses = [_posed(rig, upperarm_l=0.0), _posed(rig, upperarm_l=80.0, lowerarm_l=30.0),
             _posed(rig, upperarm_l=-40.0, lowerarm_l=90.0)]
    activate(qtbot, w)
    for frame, pose in zip((1, 11, 31), poses, strict=True):
        _scrub(w, frame, qtbot)
        w.document.apply(pose=pose)  # posing (the rig stage's FK does the same)
        w.viewport.setFocus()
        qtbot.keyClick(w.viewport, Qt.Key.Key_I)
    return poses


def _expected(keys: list[tuple[int, Pose, str]], frame: float) -> np.ndarray:
    """theta(t) = w(t) theta_b + (1 - w(t)) theta_e by slerp, with the easing of key b."""
    for (fb, pb, eb), (fe, pe, _) in itertools.pairwise(keys):
        if fb <= frame <= fe:
            s = (frame - fb) / (fe - fb)
            w_b = 1.0 - float(ease(eb, s))  # the weight of the earlier key
            out = []
            for qb, qe in zip(pb.rotations, pe.rotations, strict=True):
                sl = Slerp([0.0, 1.0], Rotation.from_quat([qb, qe]))
                out.append(sl(1.0 - w_b).as_quat())
            return np.array(out)
    raise AssertionError(frame)


def _same_rotations(a: np.ndarray, b: np.ndarray) -> float:
    d = np.minimum(np.abs(a - b).max(axis=1), np.abs(a + b).max(axis=1))
    return float(d.max())


def test_three_keys_scrub_and_play_follow_the_eased_slerp(rigged, qtbot) -> None:
    w = rigged
    poses = _key_three(w, qtbot)
    s = w.document.state
    assert s.key_frames() == (1, 11, 31)
    assert w.timeline_dock.timeline.key_track.keys == (1, 11, 31)  # markers on the track
    assert w.undo_stack.count() == 3 and w.isWindowModified()
    # the second segment eases as the key's context menu says
    menu = w.animation_controller.easing_menu_for(11)
    act = next(a for a in menu.actions() if a.text() == "Cubic In")
    act.trigger()
    assert key_at(w.document.state.keys, 11).easing == "CUBIC_IN"
    assert w.animation_controller.describe_key(11).startswith("Key at frame 11: Cubic In")
    keys = [(1, poses[0], "SINE_IN_OUT"), (11, poses[1], "CUBIC_IN"), (31, poses[2], "SINE_IN_OUT")]

    mesh, rig = s.mesh, s.rig
    for frame in (4, 11, 17, 26):
        _scrub(w, frame, qtbot)
        got = w.document.state.pose.rotations
        assert _same_rotations(got, _expected(keys, frame)) < 1e-9
        # the skin shows that pose (LBS of the interpolated pose, uploaded as float32)
        shown = np.asarray(w.viewport.mesh_data.points, dtype=np.float64)
        want = lbs_reference(mesh.vertices, rig.weights,
                             skinning_matrices(rig, w.document.state.pose))
        assert np.abs(shown - want).max() < 1e-5 * mesh.bbox_diagonal
    # between keys the arm is really between: not at either key's rotation
    _scrub(w, 6, qtbot)
    arm = rig.index("upperarm_l")
    q = w.document.state.pose.rotations[arm]
    ang = [np.degrees((Rotation.from_quat(q) * Rotation.from_quat(p.rotations[arm]).inv())
                      .magnitude()) for p in poses[:2]]
    assert min(ang) > 10.0
    # and at a key exactly the key
    _scrub(w, 11, qtbot)
    assert w.document.state.pose.equals(poses[1])

    # play: every frame shown during playback is the formula's pose of that frame
    _scrub(w, 1, qtbot)
    seen: list[tuple[int, np.ndarray]] = []
    w.document.pose_changed.connect(lambda: seen.append(
        (w.document.state.timeline.current, w.document.state.pose.rotations)))
    w.timeline_dock.timeline.set_range(1, 31)
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_Space)
    assert w.timeline_dock.timeline.playing
    qtbot.waitUntil(lambda: any(f > 20 for f, _ in seen), timeout=10000)
    qtbot.keyClick(w.viewport, Qt.Key.Key_Space)
    assert not w.timeline_dock.timeline.playing
    inside = [(f, q) for f, q in seen if f not in (1, 11, 31)]
    assert len(inside) >= 3
    for f, q in inside:
        assert _same_rotations(q, _expected(keys, f)) < 1e-9
    assert w.undo_stack.count() == 4  # scrubbing and playing made no undo steps


def test_key_shortcuts_drag_copy_paste_and_undo(rigged, qtbot) -> None:
    w = rigged
    ac = w.animation_controller
    poses = _key_three(w, qtbot)
    tl = w.timeline_dock.timeline
    # arrows on the timeline: Down = previous key, Up = next key (Blender)
    tl.slider.setFocus()
    _scrub(w, 20, qtbot)
    qtbot.keyClick(tl.slider, Qt.Key.Key_Down)
    assert w.document.state.timeline.current == 11
    qtbot.keyClick(tl.slider, Qt.Key.Key_Up)
    assert w.document.state.timeline.current == 31
    qtbot.keyClick(tl.slider, Qt.Key.Key_Up)  # no key after the last: stays
    assert w.document.state.timeline.current == 31
    # X on the timeline deletes the key at the current frame; Ctrl+Z brings it back
    qtbot.keyClick(tl.slider, Qt.Key.Key_X)
    assert w.document.state.key_frames() == (1, 11)
    qtbot.keyClick(tl.slider, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert w.document.state.key_frames() == (1, 11, 31)
    qtbot.keyClick(tl.slider, Qt.Key.Key_Delete)
    assert w.document.state.key_frames() == (1, 11)
    w.undo_stack.undo()
    # a click on a key marker makes it current and gives the track the focus: X deletes it
    w.viewport.setFocus()
    qtbot.mouseClick(tl.key_track, Qt.MouseButton.LeftButton,
                     pos=dict(tl.key_track.marker_rects())[11].center().toPoint())
    assert w.document.state.timeline.current == 11 and tl.key_track.hasFocus()
    qtbot.keyClick(tl.key_track, Qt.Key.Key_X)
    assert w.document.state.key_frames() == (1, 31)
    w.undo_stack.undo()

    # drag the marker of frame 11 to about frame 21
    track = tl.key_track
    rects = dict(track.marker_rects())
    # hovering a marker tells its easing
    centre = rects[11].center().toPoint()
    QApplication.sendEvent(track, QHelpEvent(QEvent.Type.ToolTip, centre,
                                             track.mapToGlobal(centre)))
    assert QToolTip.text().startswith("Key at frame 11: Sine In-Out")
    QToolTip.hideText()
    start = rects[11].center().toPoint()
    end = QPoint(round(track.x_of_frame(21)), start.y())
    qtbot.mousePress(track, Qt.MouseButton.LeftButton, pos=start)
    for k in range(1, 6):
        qtbot.mouseMove(track, QPoint(start.x() + (end.x() - start.x()) * k // 5, start.y()))
    qtbot.mouseRelease(track, Qt.MouseButton.LeftButton, pos=end)
    settle(qtbot, 5)
    frames = w.document.state.key_frames()
    assert len(frames) == 3 and frames[0] == 1 and frames[2] == 31
    assert abs(frames[1] - 21) <= 1 and w.undo_stack.undoText().startswith("Move key 11")
    assert key_at(w.document.state.keys, frames[1]).pose.equals(poses[1])
    w.undo_stack.undo()
    assert w.document.state.key_frames() == (1, 11, 31)
    w.undo_stack.redo()
    assert w.document.state.key_frames() == frames
    w.undo_stack.undo()

    # Ctrl+C at frame 31, Ctrl+V at frame 1 (a key): the pose and the key take the copy
    activate(qtbot, w)
    _scrub(w, 31, qtbot)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_C, Qt.KeyboardModifier.ControlModifier)
    _scrub(w, 1, qtbot)
    assert w.document.state.pose.equals(poses[0])
    qtbot.keyClick(w.viewport, Qt.Key.Key_V, Qt.KeyboardModifier.ControlModifier)
    assert w.document.state.pose.equals(poses[2])
    assert key_at(w.document.state.keys, 1).pose.equals(poses[2])
    w.undo_stack.undo()
    assert key_at(w.document.state.keys, 1).pose.equals(poses[0])
    # Alt+I in the 3D view deletes the key at the current frame (X there is the rig's X-ray)
    qtbot.keyClick(w.viewport, Qt.Key.Key_I, Qt.KeyboardModifier.AltModifier)
    assert w.document.state.key_frames() == (11, 31)
    assert ac.act_delete.toolTip().endswith("(Alt+I)")
    assert "I: insert key" in track.toolTip()


def test_playback_drops_frames_instead_of_slowing_down(rigged, qtbot) -> None:
    w = rigged
    _key_three(w, qtbot)
    tl = w.timeline_dock.timeline
    fps = 20.0
    w.document.apply(timeline=w.document.state.timeline.__class__(1, 5000, fps, 1, True))
    settle(qtbot)
    assert tl.fps == fps
    seen: list[tuple[float, int]] = []
    w.document.timeline_changed.connect(
        lambda: seen.append((time.perf_counter(), w.document.state.timeline.current)))
    # a heavy character: drawing a frame takes longer than a frame period (50 ms)
    w.document.pose_changed.connect(lambda: time.sleep(0.06))
    w.animation_controller.toggle_play()
    qtbot.wait(1500)
    label = w.animation_controller.fps_label
    assert label.isVisible() and label.text().endswith(" / 20 fps")
    shown_rate = float(label.text().split()[1])
    w.animation_controller.toggle_play()
    assert not label.isVisible()
    (t0, f0), (t1, f1) = seen[0], seen[-1]
    rate = (f1 - f0) / (t1 - t0)
    steps = np.diff([f for _, f in seen])
    # the clock, not the drawing, sets the pace: the timeline moves 20 frames a second of wall
    # time although fewer are drawn; the others are skipped
    assert 0.9 * fps < rate < 1.1 * fps, rate
    assert steps.min() >= 1 and steps.max() >= 2
    achieved = w.animation_controller.achieved_fps
    assert achieved is not None and achieved < 0.8 * fps
    assert 0.0 < shown_rate < 0.8 * fps
    assert "fps" in w.statusBar().currentMessage()


def test_onion_skin_ghosts_the_neighbour_keys_and_the_trail_follows_a_joint(rigged, qtbot) -> None:
    w = rigged
    ac = w.animation_controller
    poses = _key_three(w, qtbot)
    s = w.document.state
    mesh, rig = s.mesh, s.rig
    view_menu = next(a.menu() for a in w.menuBar().actions() if a.text() == "&View")
    assert ac.act_onion in view_menu.actions() and ac.act_trail in view_menu.actions()

    def skinned(pose: Pose) -> np.ndarray:
        return lbs_reference(mesh.vertices, rig.weights, skinning_matrices(rig, pose))

    _scrub(w, 6, qtbot)
    ac.act_onion.setChecked(True)
    shown = ac.onion.shown
    tol = 1e-9 * mesh.bbox_diagonal
    assert np.abs(shown["onion_previous"] - skinned(poses[0])).max() < tol
    assert np.abs(shown["onion_next"] - skinned(poses[1])).max() < tol
    assert w.viewport.plotter.actors["onion_next"].prop.opacity < 0.5
    _scrub(w, 11, qtbot)  # on a key: the keys either side
    assert np.abs(ac.onion.shown["onion_previous"] - skinned(poses[0])).max() < tol
    assert np.abs(ac.onion.shown["onion_next"] - skinned(poses[2])).max() < tol
    _scrub(w, 31, qtbot)  # after the last key: only the previous ghost
    assert "onion_next" not in ac.onion.shown and "onion_previous" in ac.onion.shown

    hand = rig.index("hand_l")
    w.posing_controller.select_joint(hand)
    ac.act_trail.setChecked(True)
    trail = ac.onion.shown["onion_trail"]
    t = w.document.state.timeline
    assert trail.shape == (t.end - t.start + 1, 3)
    for f in (4, 11, 20):
        pose = ac.interpolated_pose(f)
        np.testing.assert_allclose(trail[f - t.start], forward_kinematics(rig, pose)[hand, :3, 3],
                                   atol=1e-12)
    _scrub(w, 20, qtbot)
    np.testing.assert_allclose(ac.onion.shown["onion_current"][0], trail[20 - t.start])
    ac.act_onion.setChecked(False)
    ac.act_trail.setChecked(False)
    assert ac.onion.shown == {}
    assert not any(n.startswith("onion_") for n in w.viewport.plotter.actors)


def test_loop_off_stops_at_the_last_frame_and_space_toggles(rigged, qtbot) -> None:
    w = rigged
    ac = w.animation_controller
    tl = w.timeline_dock.timeline
    w.document.apply(timeline=w.document.state.timeline.__class__(1, 8, 100.0, 1, True))
    ac.act_loop.setChecked(False)  # Animation > Loop
    assert w.document.state.timeline.loop is False and tl.loop is False
    assert w.undo_stack.count() == 0  # a view setting, not an edit
    with qtbot.waitSignals([tl.play_toggled, tl.play_toggled], timeout=5000):
        ac.act_play.trigger()
    assert not tl.playing and w.document.state.timeline.current == 8
    assert "Stopped" in w.statusBar().currentMessage()
    ac.act_loop.setChecked(True)
    ac.act_play.trigger()
    qtbot.waitUntil(lambda: w.document.state.timeline.current < 8, timeout=5000)  # wrapped
    ac.act_play.trigger()
    assert not tl.playing


def test_scrubbing_follows_a_shaped_timing_curve_of_the_active_action(rigged, qtbot) -> None:
    """With the left upper arm's timing curve shaped (it reaches key 11 three frames late), a
    scrub shows that curve's in-between for the arm and the easings' for the rest; switching
    to another action puts its keys on the track, one undo step."""
    from app.commands.action_commands import NewActionCommand, SwitchActionCommand
    from app.core.playback import default_timing, sample_action
    from geometry.fcurve import timing_curve

    w = rigged
    _key_three(w, qtbot)
    s = w.document.state
    rig = s.rig
    arm = rig.index("upperarm_l")
    late = timing_curve([1, 11, 31]).moved([1], 3.0)
    curves = [default_timing(s.keys)] * rig.n_joints
    curves[arm] = late
    w.document.apply(timing=tuple(curves))
    for frame in (6, 13):
        _scrub(w, frame, qtbot)
        want = sample_action(s.keys, tuple(curves), [frame])[0]
        plain = sample_action(s.keys, (), [frame])[0]
        got = w.document.state.pose.rotations
        assert _same_rotations(got, want.rotations) < 1e-12
        assert _same_rotations(got[arm:arm + 1], plain.rotations[arm:arm + 1]) > 1e-3
        others = np.delete(np.arange(rig.n_joints), arm)
        assert _same_rotations(got[others], plain.rotations[others]) < 1e-12
    count = w.undo_stack.count()
    w.undo_stack.push(NewActionCommand(w.document, "Idle"))
    settle(qtbot)
    assert w.timeline_dock.timeline.key_track.keys == ()
    w.undo_stack.push(SwitchActionCommand(w.document, "Animation"))
    settle(qtbot)
    assert w.timeline_dock.timeline.key_track.keys == (1, 11, 31)
    assert w.document.state.timing == tuple(curves) and w.undo_stack.count() == count + 2
