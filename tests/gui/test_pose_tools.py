"""The posing tools in the real window (Pose menu, Pose dock), driven by qtbot mouse events on the
mannequin (Quaternius' male mannequin with its artist rig, shared data ``m2m_human_male``): an IK
drag, pins held by a move-gizmo drag, a rotate-gizmo drag, Flip Pose, and one undo step each."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from scipy.spatial.transform import Rotation

from app.commands.rig_commands import RotateBoneCommand
from geometry.camera import CameraState
from geometry.ik import chain_to, pole_position
from geometry.rig import Pose, forward_kinematics, quat_from_euler_degrees
from geometry.symmetry import rig_symmetry
from tests.gui.harness import activate, settle
from widgets.gizmo import VIEW_RING_SCALE

pytestmark = [pytest.mark.gui, pytest.mark.shared_data]

LEFT = Qt.MouseButton.LeftButton
NONE = Qt.KeyboardModifier.NoModifier


def look(window, *, elevation: float = 0.0, azimuth: float = 0.0, distance: float = 4.2,
         height: float = 1.0) -> CameraState:
    """The camera on a sphere around a point ``height`` above the feet, Y up (the mannequin
    faces +Z)."""
    vp = window.viewport
    el, az = np.radians(elevation), np.radians(azimuth)
    focal = np.array([0.0, height, 0.0])
    direction = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    cur = vp.camera_state()
    vp.set_camera_state(CameraState(tuple(focal + distance * direction), tuple(focal),
                                    (0.0, 1.0, 0.0), 30.0, cur.width, cur.height))
    return vp.camera_state()


def world(window, pose: Pose | None = None) -> np.ndarray:
    s = window.document.state
    return forward_kinematics(s.rig, pose or s.pose)


def drag(qtbot, widget, pixels, *, release: bool = True) -> None:
    pts = [QPoint(round(x), round(y)) for x, y in pixels]
    qtbot.mousePress(widget, LEFT, NONE, pts[0])
    for p in pts[1:]:
        qtbot.mouseMove(widget, p)
        qtbot.wait(1)
    if release:
        qtbot.mouseRelease(widget, LEFT, NONE, pts[-1])


def diagonal(window) -> float:
    v = window.document.state.mesh.vertices
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def test_an_ik_drag_of_the_hand_reaches_its_target_the_elbow_bending_to_its_pole(
        mannequin, qtbot) -> None:
    w = mannequin
    rig = w.document.state.rig
    hand, elbow, shoulder = (rig.index(n) for n in ("hand_l", "lowerarm_l", "upperarm_l"))
    cam = look(w)
    w.pose_tools_controller.act_ik.setChecked(True)
    settle(qtbot)
    start = w.document.state.pose
    p0 = world(w)[:, :3, 3]
    pole = pole_position(rig, start, hand)
    limb = float(np.linalg.norm(p0[elbow] - p0[shoulder]) + np.linalg.norm(p0[hand] - p0[elbow]))
    px = cam.project(p0[[hand]])[0]
    # up and in towards the shoulder: within reach
    path = [px + k * np.array([-6.0, -8.0]) for k in range(11)]
    drag(qtbot, w.viewport.plotter, path)
    _, _, forward = cam.frame()
    target = cam.unproject_to_plane(np.round(path[-1])[None], point=p0[hand],
                                    normal=forward)[0]
    assert np.linalg.norm(target - p0[shoulder]) < limb  # reachable
    p1 = world(w)[:, :3, 3]
    assert np.linalg.norm(p1[hand] - target) < 1e-3 * limb
    np.testing.assert_allclose(p1[shoulder], p0[shoulder], atol=1e-9)
    # the elbow bends to the pole's side of the shoulder-hand line
    u = (p1[hand] - p1[shoulder]) / np.linalg.norm(p1[hand] - p1[shoulder])

    def off(p: np.ndarray) -> np.ndarray:
        d = p - p1[shoulder]
        return d - (d @ u) * u

    assert off(p1[elbow]) @ off(pole) > 0.0
    assert np.linalg.norm(off(p1[elbow])) > 0.05 * limb  # it bent
    assert w.document.selection.active_joint == hand
    # the chain is the arm: nothing above the shoulder turned
    moved = np.flatnonzero(np.any(w.document.state.pose.rotations != start.rotations, axis=1))
    assert set(moved.tolist()) <= set(chain_to(rig, hand, shoulder).tolist())
    assert w.undo_stack.count() == 1
    w.undo_stack.undo()
    assert w.document.state.pose.equals(start, atol=0.0)


def test_esc_cancels_an_ik_drag_without_an_undo_step(mannequin, qtbot) -> None:
    w = mannequin
    rig = w.document.state.rig
    cam = look(w)
    w.pose_tools_controller.act_ik.setChecked(True)
    settle(qtbot)
    start = w.document.state.pose
    px = cam.project(world(w)[[rig.index("hand_r")], :3, 3])[0]
    path = [px + k * np.array([5.0, -6.0]) for k in range(8)]
    drag(qtbot, w.viewport.plotter, path, release=False)
    assert not w.document.state.pose.equals(start, atol=1e-6)  # live
    qtbot.keyClick(w.viewport.plotter, Qt.Key.Key_Escape)
    qtbot.mouseRelease(w.viewport.plotter, LEFT, NONE, QPoint(*np.round(path[-1]).astype(int)))
    assert w.document.state.pose.equals(start, atol=0.0)
    assert w.undo_stack.count() == 0


def test_a_pinned_foot_stays_while_the_move_gizmo_lowers_the_hips(mannequin, qtbot) -> None:
    w = mannequin
    rig = w.document.state.rig
    foot, other = rig.index("foot_l"), rig.index("foot_r")
    cam = look(w, elevation=10.0, azimuth=30.0)
    activate(qtbot, w)
    w.viewport.setFocus()
    w.document.select(joints=(foot,))
    qtbot.keyClick(w.viewport, Qt.Key.Key_P, Qt.KeyboardModifier.ShiftModifier)  # Pin
    assert w.document.state.pins == (foot,)
    np.testing.assert_allclose(w.pose_tools_controller.pin_markers.positions,
                               world(w)[[foot], :3, 3])
    w.pose_tools_controller.act_move.setChecked(True)
    settle(qtbot)
    p0 = world(w)
    root = w.pose_tools_controller.move_gizmo.centre
    px = cam.project(root[None])[0]
    # the centre dot, dragged down: the root moves in the view plane
    drag(qtbot, w.viewport.plotter, [px + np.array([0.0, 3.0 * k]) for k in range(9)])
    p1 = world(w)
    t = w.document.state.pose.translation
    assert t[1] < -0.02  # the hips went down
    assert np.linalg.norm(p1[foot, :3, 3] - p0[foot, :3, 3]) < 1e-6
    np.testing.assert_allclose(p1[foot, :3, :3], p0[foot, :3, :3], atol=1e-6)
    assert np.linalg.norm(p1[other, :3, 3] - p0[other, :3, 3]) > 0.02  # the free foot moved
    assert w.undo_stack.count() == 2  # the pin, the move
    w.undo_stack.undo()
    np.testing.assert_allclose(world(w), p0, atol=1e-12)


def test_a_45_degree_drag_of_the_view_ring_turns_the_joint_45_degrees(mannequin, qtbot) -> None:
    w = mannequin
    rig = w.document.state.rig
    j = rig.index("lowerarm_l")
    cam = look(w)
    w.document.select(joints=(j,))
    w.pose_tools_controller.act_rotate.setChecked(True)
    settle(qtbot)
    g = w.pose_tools_controller.rotate_gizmo
    r0 = world(w)[j, :3, :3]
    c = cam.project(g.centre[None])[0]
    radius = g.radius_px * VIEW_RING_SCALE
    a = np.radians(np.linspace(-90.0, -45.0, 25))  # below the centre, counter-clockwise
    drag(qtbot, w.viewport.plotter, np.column_stack([c[0] + radius * np.cos(a),
                                                     c[1] - radius * np.sin(a)]))
    r1 = world(w)[j, :3, :3]
    turn = Rotation.from_matrix(r1 @ r0.T)
    assert math.degrees(turn.magnitude()) == pytest.approx(45.0, abs=1.0)
    np.testing.assert_allclose(world(w)[j, :3, 3], world(w, Pose.identity(rig.n_joints))[j, :3, 3],
                               atol=1e-9)  # turned about itself
    assert w.undo_stack.count() == 1
    w.undo_stack.undo()
    np.testing.assert_allclose(world(w)[j, :3, :3], r0, atol=1e-12)


def test_flip_pose_gives_the_mirror_image_of_an_asymmetric_pose(mannequin, qtbot) -> None:
    w = mannequin
    d = w.document
    rig = d.state.rig
    for name, angles in (("upperarm_l", (0, 20, 50)), ("calf_r", (40, 0, 0)),
                         ("spine_02", (10, 15, 0)), ("head", (0, 30, 10))):
        w.undo_stack.push(RotateBoneCommand(d, rig.index(name),
                                            quat_from_euler_degrees(np.array(angles, float))))
    w.undo_stack.clear()
    before = world(w)[:, :3, 3]
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_F,
                   Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier)
    after = world(w)[:, :3, 3]
    sym = rig_symmetry(rig, orientation=d.state.orientation)
    other = sym.counterpart(rig.n_joints)
    err = np.linalg.norm(after - sym.mirror_points(before[other]), axis=1).max()
    assert err < 1e-6 * diagonal(w)
    assert np.linalg.norm(after - before, axis=1).max() > 0.05  # it was asymmetric
    assert w.undo_stack.count() == 1
    w.undo_stack.undo()
    np.testing.assert_allclose(world(w)[:, :3, 3], before, atol=1e-12)


def test_with_x_mirror_an_fk_turn_of_the_left_arm_turns_the_right_one_mirrored(
        mannequin, qtbot) -> None:
    w = mannequin
    d = w.document
    rig = d.state.rig
    look(w)
    activate(qtbot, w)
    w.viewport.setFocus()
    qtbot.keyClick(w.viewport, Qt.Key.Key_X, Qt.KeyboardModifier.ShiftModifier)  # X-Mirror
    assert d.view_options.x_mirror and w.pose_tools_controller.act_x_mirror.isChecked()
    w.document.select(joints=(rig.index("upperarm_l"),))
    for _ in range(4):
        qtbot.keyClick(w.viewport, Qt.Key.Key_Left)  # FK: turn 5° a press
    p = world(w)[:, :3, 3]
    sym = rig_symmetry(rig, orientation=d.state.orientation)
    left, right = rig.index("hand_l"), rig.index("hand_r")
    assert np.linalg.norm(p[left] - world(w, Pose.identity(rig.n_joints))[left, :3, 3]) > 0.1
    assert np.linalg.norm(p[right] - sym.mirror_points(p[[left]])[0]) < 1e-6 * diagonal(w)
    assert w.undo_stack.count() == 1  # the key presses of one bone merge, as before


def test_a_saved_pose_applies_from_the_dock_with_a_blend(mannequin, qtbot) -> None:
    from geometry.pose_library import apply_pose

    w = mannequin
    d = w.document
    rig = d.state.rig
    tools = w.pose_tools_controller
    q = quat_from_euler_degrees(np.array([0.0, 0.0, 60.0]))
    w.undo_stack.push(RotateBoneCommand(d, rig.index("upperarm_r"), q))
    assert tools.save_pose("wave")
    assert d.state.pose_library.names == ("wave",)
    named = d.state.pose_library.get("wave")
    w.posing_controller.reset_pose()
    rest = d.state.pose
    w.pose_panel.show()
    settle(qtbot)
    assert w.pose_panel.chosen == "wave"
    w.pose_panel.blend.setValue(50)
    n = w.undo_stack.count()
    qtbot.mouseClick(w.pose_panel.apply_button, LEFT)
    assert d.state.pose.equals(apply_pose(rig, rest, named, 0.5), atol=1e-12)
    assert not d.state.pose.equals(rest, atol=1e-3)
    assert w.undo_stack.count() == n + 1
    qtbot.mouseClick(w.pose_panel.delete_button, LEFT)
    assert d.state.pose_library.names == () and w.pose_panel.poses.count() == 0
    w.undo_stack.undo()
    assert w.pose_panel.poses.count() == 1


def test_a_pose_of_the_selected_joints_turns_only_them(mannequin, qtbot) -> None:
    w = mannequin
    d = w.document
    rig = d.state.rig
    tools = w.pose_tools_controller
    arm, leg = rig.index("upperarm_r"), rig.index("thigh_l")
    w.undo_stack.push(RotateBoneCommand(d, arm, quat_from_euler_degrees(np.array([0, 0, 60.0]))))
    w.undo_stack.push(RotateBoneCommand(d, leg, quat_from_euler_degrees(np.array([30.0, 0, 0]))))
    assert not tools.save_pose("arm", selected=True)  # nothing selected: nothing stored
    d.select(joints=(arm,))
    assert tools.save_pose("arm", selected=True)
    named = d.state.pose_library.get("arm")
    assert named.joints == ("upperarm_r",) and named.translation is None
    posed = d.state.pose
    w.posing_controller.reset_pose()
    w.undo_stack.push(RotateBoneCommand(d, leg, quat_from_euler_degrees(np.array([-20.0, 0, 0]))))
    before = d.state.pose
    assert tools.apply_library_pose("arm")
    after = d.state.pose
    np.testing.assert_allclose(np.abs(after.rotations[arm] @ posed.rotations[arm]), 1.0,
                               atol=1e-12)
    others = np.arange(rig.n_joints) != arm
    np.testing.assert_array_equal(after.rotations[others], before.rotations[others])


def test_a_drag_draws_the_coarse_mesh_while_the_fine_one_is_too_slow_and_the_fine_on_release(
        trex, qtbot) -> None:
    from tests.gui.test_deform_gui import choose

    w, dc = trex, trex.deform_controller
    choose(w, qtbot, "DUAL_RESOLUTION")
    rig = w.document.state.rig
    w.pose_tools_controller.act_ik.setChecked(True)
    settle(qtbot)
    cam = w.viewport.camera_state()
    px = cam.project(world(w)[:, :3, 3])
    # the joint farthest on screen from every other (a press there picks it alone)
    gaps = np.linalg.norm(px[:, None] - px[None], axis=2) + 1e9 * np.eye(len(px))
    gaps[rig.parents < 0] = 0.0
    j = int(np.argmax(gaps.min(axis=1)))
    fine = w.viewport.plotter.actors["mesh"]
    qtbot.wait(300)  # no motion before
    dc.fine_draw_ms = 1000.0  # slower than a frame at the timeline's fps
    path = [px[j] + k * np.array([-4.0, -3.0]) for k in range(10)]
    n = w.undo_stack.count()  # the method's choice
    drag(qtbot, w.viewport.plotter, path, release=False)
    assert w.pose_tools_controller._drag is not None
    assert dc.showing_coarse and not fine.GetVisibility()
    qtbot.mouseRelease(w.viewport.plotter, LEFT, NONE, QPoint(*np.round(path[-1]).astype(int)))
    assert not dc.showing_coarse and fine.GetVisibility()  # at once, not when a timer says
    assert w.undo_stack.count() == n + 1


def test_with_stretch_limbs_an_ik_drag_out_of_reach_lengthens_the_arm_to_the_target(
        mannequin, qtbot) -> None:
    w = mannequin
    rig = w.document.state.rig
    hand, shoulder = rig.index("hand_l"), rig.index("upperarm_l")
    cam = look(w)
    w.sketch_controller.act_stretch.setChecked(True)
    w.pose_tools_controller.act_ik.setChecked(True)
    settle(qtbot)
    p0 = world(w)[:, :3, 3]
    px = cam.project(p0[[hand]])[0]
    away = px - cam.project(p0[[shoulder]])[0]
    path = [px + k * 0.06 * away for k in range(11)]  # on along the arm: 60 % further out
    drag(qtbot, w.viewport.plotter, path)
    _, _, forward = cam.frame()
    target = cam.unproject_to_plane(np.round(path[-1])[None], point=p0[hand],
                                    normal=forward)[0]
    limb = float(np.linalg.norm(p0[hand] - p0[shoulder]))
    assert np.linalg.norm(target - p0[shoulder]) > 1.3 * limb  # out of reach
    p1 = world(w)[:, :3, 3]
    assert np.linalg.norm(p1[hand] - target) < 1e-3 * limb
    assert w.document.state.pose.stretch[[rig.index("lowerarm_l"), hand]].max() > 1.2


def test_a_pinned_foot_stays_while_fk_keys_turn_the_pelvis(mannequin, qtbot) -> None:
    w = mannequin
    rig = w.document.state.rig
    foot = rig.index("foot_r")
    look(w)
    activate(qtbot, w)
    w.viewport.setFocus()
    w.document.select(joints=(foot,))
    w.pose_tools_controller.toggle_pins()
    p0 = world(w)
    w.document.select(joints=(rig.index("pelvis"),))
    for _ in range(3):
        qtbot.keyClick(w.viewport, Qt.Key.Key_PageUp)  # roll the hips 5° a press
    p1 = world(w)
    assert np.linalg.norm(p1[rig.index("foot_l"), :3, 3] - p0[rig.index("foot_l"), :3, 3]) > 0.01
    assert np.linalg.norm(p1[foot, :3, 3] - p0[foot, :3, 3]) < 1e-6
