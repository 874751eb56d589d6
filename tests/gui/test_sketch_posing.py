"""Sketch posing through the real window, with no person: target poses of a rigged character are
projected with the viewport's camera and drawn as qtbot mouse events over the stroke overlay.

The character is Quaternius' male mannequin with its artist rig (shared data, CC0).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QCursor

from app.commands.rig_commands import BindSkinCommand
from app.main_window import Mode
from geometry.bones import pose_from_chain_positions
from geometry.camera import CameraState
from geometry.deform import Method
from geometry.io.rignet import read_rignet
from geometry.polyline import resample_polyline
from geometry.rig import Pose, forward_kinematics
from geometry.sketch import project_to_ground
from tests.gui.harness import prepared, settle

LEFT = Qt.MouseButton.LeftButton
ARM = ("upperarm_l", "lowerarm_l", "hand_l")
SPINE_TO_HAND = ("spine_01", "spine_02", "spine_03", "clavicle_l", *ARM)
#: the issue's bound: joints within 2% of the limb's length of the target
TOLERANCE = 0.02


@pytest.fixture
def human(make_window, shared_data, qtbot):
    """The window showing the mannequin bound to its ground-truth rig, in sketch mode, shown by
    LBS: chosen over the dual resolution the binding turns on, as the sketch overlay's baseline
    image (tests/rendering/baseline/sketch_overlay.png) was made with LBS; by the dual
    resolution that image differs (error 58 against the threshold of 30)."""
    w = make_window()
    mesh_path = shared_data / "meshes" / "m2m_human_male.obj"
    assert w.open_file(mesh_path)
    rig = read_rignet(shared_data / "rigs" / "m2m_human_male_rig.txt",
                      n_vertices=w.document.state.mesh.n_vertices)
    w.undo_stack.push(BindSkinCommand(w.document, rig))
    prepared(qtbot, w)
    w.document.apply(smoothing=replace(w.document.state.smoothing, method=Method.LBS))
    settle(qtbot)
    w.undo_stack.clear()
    w.set_mode(Mode.SKETCH)
    # a real pointer moved over the window would mix its events into the synthetic strokes
    w.sketch_controller.cursor_to_shadow = False
    settle(qtbot)
    return w


def look(window, *, elevation: float, azimuth: float = 0.0, distance: float = 4.2,
         height: float = 1.1) -> CameraState:
    """Put the camera on a sphere around a point ``height`` above the feet, Y up."""
    vp = window.viewport
    el, az = np.radians(elevation), np.radians(azimuth)
    focal = np.array([0.0, height, 0.0])
    direction = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
    cur = vp.camera_state()
    cam = CameraState(tuple(focal + distance * direction), tuple(focal), (0.0, 1.0, 0.0), 30.0,
                      cur.width, cur.height)
    vp.set_camera_state(cam)
    return vp.camera_state()


def joints(window, names) -> np.ndarray:
    return np.array([window.document.state.rig.index(n) for n in names])


def positions(window, pose: Pose | None = None) -> np.ndarray:
    s = window.document.state
    return forward_kinematics(s.rig, pose or s.pose)[:, :3, 3]


def in_plane_target(window, chain: np.ndarray, turns_deg: list[float]) -> np.ndarray:
    """Joint positions of a pose whose chain lies in the view plane through its first joint.

    Bone ``i`` points along the screen's right axis turned by ``turns_deg[i]`` (counter-clockwise
    on screen); the rig's bone lengths are kept (the pose is built by the rig itself).
    """
    cam = window.viewport.camera_state()
    right, up, _ = cam.frame()
    pos = positions(window)
    flat = [pos[chain[0]]]
    for k, a in enumerate(np.radians(turns_deg)):
        length = np.linalg.norm(pos[chain[k + 1]] - pos[chain[k]])
        flat.append(flat[-1] + length * (np.cos(a) * right + np.sin(a) * up))
    target = pose_from_chain_positions(window.document.state.rig, chain, np.array(flat),
                                       base_pose=window.document.state.pose)
    return positions(window, target)[chain]


def screen_path(camera: CameraState, polyline: np.ndarray, n: int = 60) -> list[tuple[int, int]]:
    """Mouse positions along a 3D polyline: about ``n``, each vertex (a joint) among them."""
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    counts = np.maximum(2, np.round(n * seg / seg.sum()).astype(int))
    pts = [resample_polyline(polyline[i:i + 2], c)[:-1] for i, c in enumerate(counts)]
    px = camera.project(np.vstack([*pts, polyline[-1:]]))
    return [(round(float(x)), round(float(y))) for x, y in px]


def draw(qtbot, widget, points: list[tuple[int, int]], *, release: bool = True) -> None:
    qtbot.mousePress(widget, LEFT, pos=QPoint(*points[0]))
    for p in points[1:]:
        qtbot.mouseMove(widget, pos=QPoint(*p))
    if release:
        qtbot.mouseRelease(widget, LEFT, pos=QPoint(*points[-1]))


def view_plane_error(camera: CameraState, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    right, up, _ = camera.frame()
    d = a - b
    return np.hypot(d @ right, d @ up)


def limb_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def test_hover_highlights_the_limb_and_snaps_to_it(human, qtbot) -> None:
    cam = look(human, elevation=10.0)
    overlay = human.viewport.strokes
    sc = human.sketch_controller
    arm = joints(human, ("clavicle_l", *ARM))
    pos = positions(human)
    mid = cam.project(0.5 * (pos[arm[1]] + pos[arm[2]]))[0]
    qtbot.mouseMove(overlay, pos=QPoint(int(mid[0]), int(mid[1]) + 5))
    highlight = sc.guides.line("highlight")
    assert highlight is not None
    np.testing.assert_allclose(highlight, cam.project(pos[arm]), atol=1e-6)
    snap = sc.guides.snap_point
    assert snap is not None and abs(snap[0] - mid[0]) < 6 and abs(snap[1] - mid[1]) < 2
    qtbot.mouseMove(overlay, pos=QPoint(5, 5))  # empty corner: nothing lit
    assert sc.guides.line("highlight") is None and sc.guides.snap_point is None


def test_arm_stroke_poses_the_arm_in_the_view_plane_as_one_undo_step(human, qtbot) -> None:
    cam = look(human, elevation=10.0, azimuth=15.0)
    chain = joints(human, ARM)
    target = in_plane_target(human, chain, [60.0, 120.0])
    rest_pose = human.document.state.pose
    rest_points = np.asarray(human.viewport.mesh_data.points, dtype=np.float64).copy()
    path = screen_path(cam, target)
    sc = human.sketch_controller
    draw(qtbot, human.viewport.strokes, path, release=False)
    # the predicted limb is on screen before release and ends at the target hand
    predicted = sc.guides.line("predicted")
    assert predicted is not None and sc.guides.end_point is not None
    assert np.linalg.norm(sc.guides.end_point - cam.project(target[-1:])[0]) < 4.0
    qtbot.mouseRelease(human.viewport.strokes, LEFT, pos=QPoint(*path[-1]))
    got = positions(human)[chain]
    err = view_plane_error(cam, got, target) / limb_length(target)
    assert err.max() < TOLERANCE, f"view-plane error {err.max():.3%} of the limb"
    assert human.undo_stack.count() == 1
    assert human.undo_stack.undoText() == "Sketch upperarm_l"
    # the skin followed: the left hand moved, the right foot did not
    rig = human.document.state.rig
    w = rig.weights
    pts = np.asarray(human.viewport.mesh_data.points, dtype=np.float64)
    moved = np.linalg.norm(pts - rest_points, axis=1)
    hand = np.asarray(w[:, [rig.index("hand_l")]].toarray()).ravel() > 0.5
    foot = np.asarray(w[:, [rig.index("foot_r")]].toarray()).ravel() > 0.5
    assert moved[hand].min() > 0.1 and moved[foot].max() < 1e-6
    # the shadow is offered for the depth stroke
    assert sc.shadow_pixels is not None and sc.guides.line("shadow") is not None
    human.undo_stack.undo()
    assert human.document.state.pose is rest_pose
    assert sc.guides.line("shadow") is None and sc.shadow_pixels is None
    human.undo_stack.redo()  # a redone pose is not the stroke's any more: no shadow comes back
    assert sc.shadow_pixels is None


def test_escape_after_a_stroke_hides_the_shadow(human, qtbot) -> None:
    cam = look(human, elevation=30.0, azimuth=-30.0, height=0.9, distance=5.0)
    chain = joints(human, ARM)
    draw(qtbot, human.viewport.strokes, screen_path(cam, in_plane_target(human, chain, [60, 120])))
    sc = human.sketch_controller
    shadow = sc.shadow_pixels
    assert shadow is not None
    qtbot.keyClick(human.viewport.strokes, Qt.Key.Key_Escape)
    assert sc.shadow_pixels is None and sc.guides.line("shadow") is None
    # a stroke from where the shadow was is no depth stroke now: it poses the foot there
    start = np.round(shadow[0]).astype(int)
    draw(qtbot, human.viewport.strokes, [(start[0] + 3 * i, start[1]) for i in range(20)])
    assert human.undo_stack.count() == 2 and "depth" not in human.undo_stack.undoText()


def test_ground_stroke_sets_depth_and_merges_into_the_same_command(human, qtbot) -> None:
    cam = look(human, elevation=35.0, azimuth=-35.0, height=0.7, distance=4.6)
    chain = joints(human, ARM)
    rig = human.document.state.rig
    pos = positions(human)
    # a target reaching forwards and down, out of the view plane
    flat = [pos[chain[0]]]
    for k, d in enumerate(([0.6, -0.3, 0.75], [0.1, 0.35, 0.93])):
        length = np.linalg.norm(pos[chain[k + 1]] - pos[chain[k]])
        flat.append(flat[-1] + length * np.array(d) / np.linalg.norm(d))
    target = positions(human, pose_from_chain_positions(rig, chain, np.array(flat)))[chain]
    overlay = human.viewport.strokes
    human.sketch_controller.cursor_to_shadow = True
    draw(qtbot, overlay, screen_path(cam, target))
    human.sketch_controller.cursor_to_shadow = False
    after_first = positions(human)[chain]
    size = limb_length(target)
    err_view = view_plane_error(cam, after_first, target) / size
    assert np.linalg.norm(after_first - target, axis=1).max() / size > TOLERANCE  # no depth yet
    up = np.array([0.0, 1.0, 0.0])
    height = float(human.document.state.mesh.vertices[:, 1].min())
    shadow = project_to_ground(target, up=up, height=height)
    shown = human.sketch_controller.shadow_pixels
    start = screen_path(cam, shadow)[0]
    assert np.linalg.norm(shown[0] - start) < 2.0  # the shadow starts under the start joint
    # ... and the pointer was put there, ready for the depth stroke
    cursor = overlay.mapFromGlobal(QCursor.pos())
    assert np.hypot(cursor.x() - shown[0][0], cursor.y() - shown[0][1]) <= 1.0
    QCursor.setPos(overlay.screen().geometry().bottomRight())  # out of the synthetic stroke's way
    settle(qtbot)
    draw(qtbot, overlay, screen_path(cam, shadow))
    got = positions(human)[chain]
    err3d = np.linalg.norm(got - target, axis=1) / size
    assert err3d.max() < TOLERANCE, f"3D error {err3d.max():.3%} (view plane {err_view.max():.3%})"
    assert human.undo_stack.count() == 1
    assert human.undo_stack.undoText() == "Sketch upperarm_l (with depth)"
    human.undo_stack.undo()
    assert human.document.state.pose.equals(Pose.identity(rig.n_joints))


def test_whole_chain_stroke_from_spine_to_hand(human, qtbot) -> None:
    cam = look(human, elevation=5.0)
    chain = joints(human, SPINE_TO_HAND)
    target = in_plane_target(human, chain, [75.0, 70.0, 65.0, 10.0, 40.0, 80.0])
    right_hand = positions(human)[human.document.state.rig.index("hand_r")]
    draw(qtbot, human.viewport.strokes, screen_path(cam, target, 120))
    got = positions(human)
    err = view_plane_error(cam, got[chain], target) / limb_length(target)
    assert err.max() < TOLERANCE, f"view-plane error {err.max():.3%} of the chain"
    assert human.undo_stack.undoText() == "Sketch spine_01–hand_l"
    # the other arm rode along on the bent spine, unposed
    assert np.linalg.norm(got[human.document.state.rig.index("hand_r")] - right_hand) > 0.05


@pytest.mark.parametrize(
    ("case", "word"),
    [("nowhere", "No limb"), ("click", "click"), ("back", "doubles back"),
     ("outside", "left the view"), ("escape", "cancelled")],
)
def test_bad_strokes_say_why_and_leave_the_pose(human, qtbot, case: str, word: str) -> None:
    cam = look(human, elevation=10.0)
    overlay = human.viewport.strokes
    pos = positions(human)
    elbow = cam.project(pos[joints(human, ["lowerarm_l"])])[0]
    ex, ey = int(elbow[0]), int(elbow[1])
    pose = human.document.state.pose
    if case == "nowhere":
        draw(qtbot, overlay, [(8 + 4 * i, cam.height - 8) for i in range(20)])
    elif case == "click":
        qtbot.mouseClick(overlay, LEFT, pos=QPoint(ex, ey))
    elif case == "back":
        draw(qtbot, overlay, [(ex, ey - 3 * i) for i in range(20)]
             + [(ex, ey - 57 + 3 * i) for i in range(1, 20)])
    elif case == "outside":
        draw(qtbot, overlay, [(ex + 40 * i, ey) for i in range(30)])
    else:
        draw(qtbot, overlay, [(ex, ey - 4 * i) for i in range(15)], release=False)
        assert human.sketch_controller.guides.line("predicted") is not None
        qtbot.keyClick(overlay, Qt.Key.Key_Escape)
        qtbot.mouseRelease(overlay, LEFT, pos=QPoint(ex, ey - 56))
        assert human.sketch_controller.guides.line("predicted") is None
    assert word in human.sketch_controller.last_message
    assert human.document.state.pose is pose
    assert human.undo_stack.count() == 0


def test_sketch_without_a_rig_says_what_to_do(window, qtbot) -> None:
    window.set_mode(Mode.SKETCH)
    draw(qtbot, window.viewport.strokes, [(200 + 3 * i, 200) for i in range(20)])
    assert "Bind Skin" in window.sketch_controller.last_message
    assert window.undo_stack.count() == 0


def test_navigation_popup_orbits_and_zooms(human, qtbot) -> None:
    sc = human.sketch_controller
    assert sc.navigation.isVisible()
    before = human.viewport.camera_state()
    qtbot.mouseClick(sc.navigation.buttons["left"], LEFT)
    after = human.viewport.camera_state()
    f = np.array(before.focal_point)
    a, b = np.array(before.position) - f, np.array(after.position) - f
    # azimuth turns about the view-up axis (Y here): compare the horizontal parts
    ha, hb = a[[0, 2]], b[[0, 2]]
    angle = np.degrees(np.arccos(ha @ hb / np.linalg.norm(ha) / np.linalg.norm(hb)))
    assert angle == pytest.approx(sc.navigation.STEP_DEG, abs=0.1)
    qtbot.mouseClick(sc.navigation.buttons["zoom_in"], LEFT)
    c = np.array(human.viewport.camera_state().position) - f
    assert np.linalg.norm(c) == pytest.approx(np.linalg.norm(b) / sc.navigation.ZOOM, rel=1e-6)
    # a shadow on screen follows the camera
    chain = joints(human, ARM)
    cam = look(human, elevation=30.0, azimuth=-30.0, height=0.9, distance=5.0)
    draw(qtbot, human.viewport.strokes, screen_path(cam, in_plane_target(human, chain, [60, 120])))
    assert sc.shadow_pixels is not None, sc.last_message
    qtbot.mouseClick(sc.navigation.buttons["up"], LEFT)
    cam = human.viewport.camera_state()
    height = float(human.document.state.mesh.vertices[:, 1].min())
    ground = project_to_ground(positions(human)[chain], up=np.array([0.0, 1, 0]), height=height)
    np.testing.assert_allclose(sc.shadow_pixels, cam.project(ground), atol=1e-6)
    human.set_mode(Mode.NAVIGATE)
    assert not sc.navigation.isVisible()
