"""Rotate and move gizmos on the demo character: real mouse drags on a Viewport's render widget."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TypeVar

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from tests.gui.harness import settle
from tests.widgets.tool_events import CTRL, LEFT, NONE, Recorder, drag
from widgets.gizmo import RING_RADIUS_PX, VIEW_RING_SCALE, MoveGizmo, RotateGizmo
from widgets.viewport_tool import AXIS_COLORS, HIGHLIGHT_WIDTH, VIEW_COLOR, towards_eye

G = TypeVar("G", RotateGizmo, MoveGizmo)


def arc(centre_px: np.ndarray, radius: float, start_deg: float, sweep_deg: float,
        steps: int = 24) -> np.ndarray:
    """Pixels on a circle around ``centre_px``, counter-clockwise on screen (y down)."""
    a = np.radians(start_deg + np.linspace(0.0, sweep_deg, steps + 1))
    return np.column_stack([centre_px[0] + radius * np.cos(a), centre_px[1] - radius * np.sin(a)])


def _screen_angle(p: np.ndarray, c: np.ndarray) -> float:
    return math.degrees(math.atan2(-(p[1] - c[1]), p[0] - c[0]))


@pytest.fixture
def centre(demo_loaded) -> np.ndarray:
    lo, hi = demo_loaded.mesh.bounds
    return (np.asarray(lo) + np.asarray(hi)) / 2.0


def _placed(kind: type[G], viewport, centre: np.ndarray, qtbot) -> Iterator[G]:
    g = kind(viewport)
    g.set_frame(centre)
    settle(qtbot)
    yield g
    g.close()


@pytest.fixture
def rotate(viewport, centre, qtbot) -> Iterator[RotateGizmo]:
    yield from _placed(RotateGizmo, viewport, centre, qtbot)


@pytest.fixture
def move(viewport, centre, qtbot) -> Iterator[MoveGizmo]:
    yield from _placed(MoveGizmo, viewport, centre, qtbot)


def _ring_start(gizmo: RotateGizmo, viewport, handle: str) -> tuple[np.ndarray, float, float]:
    """A pixel on the ring's visible arc (its middle, nearest the eye) and its screen angle and
    distance around the projected centre."""
    cam = viewport.camera_state()
    ring = gizmo.ring(handle, cam)
    c_px = cam.project(gizmo.centre[None])[0]
    p = cam.project(ring[len(ring) // 2][None])[0]
    return c_px, _screen_angle(p, c_px), float(np.linalg.norm(p - c_px))


@pytest.mark.parametrize("handle", ["view", "z"])
def test_a_45_degree_arc_turns_45_degrees(rotate, viewport, qtbot, handle) -> None:
    rec = Recorder(rotate, "rotating", "rotated")
    c_px, a0, r = _ring_start(rotate, viewport, handle)
    drag(qtbot, viewport.plotter, arc(c_px, r, a0, 45.0))
    assert rec["drag_started"] == [(handle,)]
    assert len(rec["rotated"]) == 1 and not rec["cancelled"]
    axis, angle = rec["rotated"][0]
    # the home view looks at the character's front (+Z) from a little above and to its left:
    # +Z points towards the eye, so a counter-clockwise arc is a positive turn about +Z
    assert math.degrees(angle) == pytest.approx(45.0, abs=1.0)
    if handle == "z":
        np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-12)
    else:
        cam = viewport.camera_state()
        np.testing.assert_allclose(axis, towards_eye(cam, rotate.centre), atol=1e-9)
    # live updates ran up to the final value, and the camera never moved under the drag
    assert len(rec["rotating"]) >= 20
    assert rec["rotating"][-1][1] == pytest.approx(angle)
    assert rotate.dragging is None


def test_the_ring_point_follows_the_pointer_round_a_face_on_ring(viewport, centre, qtbot) -> None:
    """Seen along -Z the Z ring faces the eye: turning the grabbed point by the emitted angle
    brings it under the pointer's direction (the sign is right-handed about the axis)."""
    cam = viewport.plotter.camera
    cam.focal_point = tuple(centre)
    cam.position = tuple(centre + np.array([0.0, 0.0, 3.0]))
    cam.up = (0.0, 1.0, 0.0)
    viewport.render()
    g = RotateGizmo(viewport)
    g.set_frame(centre, Rotation.from_euler("z", 30, degrees=True).as_matrix())
    settle(qtbot)
    rec = Recorder(g, "rotated")
    c_px, a0, r = _ring_start(g, viewport, "z")
    assert r == pytest.approx(RING_RADIUS_PX, rel=0.02)
    grab = g.ring("z", viewport.camera_state())[len(g.ring("z", viewport.camera_state())) // 2]
    for sweep in (-60.0, 100.0):
        rec["rotated"].clear()
        drag(qtbot, viewport.plotter, arc(c_px, r, a0, sweep))
        axis, angle = rec["rotated"][0]
        assert math.degrees(angle) == pytest.approx(sweep, abs=1.0)
        turned = centre + Rotation.from_rotvec(axis * angle).apply(grab - centre)
        px = viewport.camera_state().project(turned[None])[0]
        assert _screen_angle(px, c_px) == pytest.approx(a0 + sweep, abs=1.0)
    g.close()


def test_ctrl_snaps_47_degrees_to_45(rotate, viewport, qtbot) -> None:
    rec = Recorder(rotate, "rotating", "rotated")
    c_px, a0, r = _ring_start(rotate, viewport, "view")
    path = arc(c_px, r, a0, 47.0)
    drag(qtbot, viewport.plotter, path, release=False)
    assert math.degrees(rec["rotating"][-1][1]) == pytest.approx(47.0, abs=1.0)
    # Ctrl pressed while dragging snaps at once, released lets go again
    qtbot.keyPress(viewport, Qt.Key.Key_Control, CTRL)
    assert math.degrees(rec["rotating"][-1][1]) == pytest.approx(45.0, abs=1e-9)
    qtbot.keyRelease(viewport, Qt.Key.Key_Control, NONE)
    assert math.degrees(rec["rotating"][-1][1]) == pytest.approx(47.0, abs=1.0)
    qtbot.mouseRelease(viewport.plotter, LEFT, CTRL, QPoint(round(path[-1][0]),
                                                           round(path[-1][1])))
    assert math.degrees(rec["rotated"][0][1]) == pytest.approx(45.0, abs=1e-9)
    # and without Ctrl the same arc gives 47
    rec["rotated"].clear()
    drag(qtbot, viewport.plotter, path)
    assert math.degrees(rec["rotated"][0][1]) == pytest.approx(47.0, abs=1.0)


def test_an_edge_on_ring_turns_by_the_travel_along_its_tangent(rotate, viewport, qtbot) -> None:
    """The Y ring seen from just above its plane: the pointer's travel along the ring's line on
    screen over its radius is the angle (its front point rolls with the pointer)."""
    cam = viewport.plotter.camera
    c = rotate.centre
    cam.focal_point = tuple(c)
    cam.position = tuple(c + np.array([0.0, 0.3, 3.0]))  # about 6° above the ring's plane
    cam.up = (0.0, 1.0, 0.0)
    viewport.render()
    settle(qtbot)
    rec = Recorder(rotate, "rotated")
    ring = rotate.ring("y", viewport.camera_state())
    # grabbed off the centre (where the edge-on X ring crosses); the front point turns about +Y
    # towards +X, to the right on screen
    start = viewport.camera_state().project(ring[3 * len(ring) // 4][None])[0]
    travel = 0.5 * RING_RADIUS_PX
    path = [start + np.array([k * travel / 10, 0.0]) for k in range(11)]
    drag(qtbot, viewport.plotter, path)
    _, angle = rec["rotated"][0]
    assert angle == pytest.approx(0.5, rel=0.05)


def test_esc_and_a_right_click_cancel_a_rotation(rotate, viewport, qtbot) -> None:
    rec = Recorder(rotate, "rotating", "rotated")
    c_px, a0, r = _ring_start(rotate, viewport, "view")
    path = arc(c_px, r, a0, 30.0)
    before = viewport.camera_state()
    drag(qtbot, viewport.plotter, path, release=False)
    assert rec["rotating"]
    qtbot.keyClick(viewport, Qt.Key.Key_Escape)
    assert rec["cancelled"] == [()] and rotate.dragging is None
    n = len(rec["rotating"])
    qtbot.mouseMove(viewport.plotter, QPoint(round(path[0][0]), round(path[0][1])))
    qtbot.mouseRelease(viewport.plotter, LEFT, NONE, QPoint(round(path[0][0]),
                                                           round(path[0][1])))
    assert len(rec["rotating"]) == n and not rec["rotated"]
    drag(qtbot, viewport.plotter, path, release=False)
    end = QPoint(round(path[-1][0]), round(path[-1][1]))
    qtbot.mousePress(viewport.plotter, Qt.MouseButton.RightButton, NONE, end)
    qtbot.mouseRelease(viewport.plotter, Qt.MouseButton.RightButton, NONE, end)
    qtbot.mouseRelease(viewport.plotter, LEFT, NONE, end)
    assert len(rec["cancelled"]) == 2 and not rec["rotated"]
    # a click on a ring without motion is no edit either
    qtbot.mouseClick(viewport.plotter, LEFT, NONE, QPoint(round(path[0][0]), round(path[0][1])))
    assert len(rec["cancelled"]) == 3 and not rec["rotated"]
    assert viewport.camera_state() == before  # the camera never turned under the gizmo


def test_a_press_off_the_rings_turns_the_camera(rotate, viewport, qtbot) -> None:
    rec = Recorder(rotate, "rotated")
    before = viewport.camera_state()
    drag(qtbot, viewport.plotter, [(30 + 10 * k, 40) for k in range(10)])
    assert not rec["drag_started"] and not rec["rotated"]
    assert viewport.camera_state().position != before.position


def test_hover_highlights_the_ring_under_the_pointer(rotate, viewport, qtbot) -> None:
    c_px, a0, r = _ring_start(rotate, viewport, "x")
    p = QPoint(round(c_px[0] + r * math.cos(math.radians(a0))),
               round(c_px[1] - r * math.sin(math.radians(a0))))
    qtbot.mouseMove(viewport.plotter, p)  # with no button down Qt moves the cursor: wait
    qtbot.waitUntil(lambda: rotate.hovered == "x", timeout=2000)
    ring = rotate._rings["x"]
    assert ring.prop.line_width == HIGHLIGHT_WIDTH
    assert min(ring.prop.color.float_rgb) > min(AXIS_COLORS[0]) + 0.3  # brighter than the plain red
    qtbot.mouseMove(viewport.plotter, QPoint(10, 10))
    qtbot.waitUntil(lambda: rotate.hovered is None, timeout=2000)
    np.testing.assert_allclose(ring.prop.color.float_rgb, AXIS_COLORS[0], atol=0.01)


def test_rings_are_drawn_in_their_colours_over_the_mesh(rotate, viewport, qtbot) -> None:
    cam = viewport.camera_state()
    img = viewport.screenshot()
    expected = {"x": AXIS_COLORS[0], "y": AXIS_COLORS[1], "z": AXIS_COLORS[2],
                "view": VIEW_COLOR}
    for handle, color in expected.items():
        ring = rotate.ring(handle, cam)
        # a few points of the arc, away from the crossings with the other rings
        px = cam.project(ring[[len(ring) // 3, len(ring) // 2 + 7, 2 * len(ring) // 3]])
        for x, y in px:
            patch = img[int(y) - 1:int(y) + 2, int(x) - 1:int(x) + 2].reshape(-1, 3)
            err = np.abs(patch.astype(float) - np.asarray(color) * 255).max(axis=1)
            assert err.min() < 40, (handle, x, y, patch)
    # the view ring's radius on screen
    c_px = cam.project(rotate.centre[None])[0]
    r = np.linalg.norm(cam.project(rotate.ring("view", cam)) - c_px, axis=1)
    np.testing.assert_allclose(r, VIEW_RING_SCALE * RING_RADIUS_PX, rtol=0.01)


# --------------------------------------------------------------------------- move


def test_an_arrow_drag_moves_along_its_axis_to_the_pointer(move, viewport, qtbot) -> None:
    rec = Recorder(move, "moving", "moved")
    cam = viewport.camera_state()
    centre = move.centre
    a, b = move.arrows["x"]
    grab = a + 0.6 * (b - a)
    pa, pb = cam.project(np.stack([grab, b]))
    d = (pb - pa) / np.linalg.norm(pb - pa)
    path = [pa + k * 12.0 * d for k in range(11)]  # 120 px along the arrow on screen
    drag(qtbot, viewport.plotter, path)
    assert rec["drag_started"] == [("x",)]
    (t,) = rec["moved"][0]
    assert abs(t[1]) < 1e-12 and abs(t[2]) < 1e-12
    # the point of the axis that projects to the release pixel (found independently)
    end = np.round(path[-1])
    x = np.array([1.0, 0.0, 0.0])
    best = minimize_scalar(
        lambda s: float(np.linalg.norm(cam.project((grab + s * x)[None])[0] - end)),
        bounds=(-2.0, 2.0), method="bounded", options={"xatol": 1e-10})
    assert t[0] == pytest.approx(best.x, rel=0.01)
    assert np.linalg.norm(cam.project((grab + t)[None])[0] - end) < 1.0
    np.testing.assert_allclose(rec["moving"][-1][0], t)
    np.testing.assert_allclose(move.centre, centre)  # the caller moves the gizmo to the root


def test_the_ground_square_moves_in_the_ground_plane_under_the_pointer(move, viewport,
                                                                      qtbot) -> None:
    rec = Recorder(move, "moved")
    cam = viewport.camera_state()
    corners = cam.project(move.square)
    start = corners.mean(axis=0)
    path = [start + k * np.array([-9.0, 6.0]) for k in range(11)]
    drag(qtbot, viewport.plotter, path)
    assert rec["drag_started"] == [("plane",)]
    (t,) = rec["moved"][0]
    assert abs(t[1]) < 1e-12  # Y up: the ground plane is XZ
    p0 = cam.unproject_to_plane(np.round(start)[None], point=move.centre,
                                normal=[0.0, 1.0, 0.0])[0]
    assert np.linalg.norm(cam.project((p0 + t)[None])[0] - np.round(path[-1])) < 1.0


def test_ctrl_snaps_a_move_to_the_step_and_esc_cancels(move, viewport, qtbot) -> None:
    move.snap_step = 0.1
    rec = Recorder(move, "moving", "moved")
    cam = viewport.camera_state()
    a, b = move.arrows["y"]
    pa, pb = cam.project(np.stack([(a + b) / 2, b]))
    d = (pb - pa) / np.linalg.norm(pb - pa)
    path = [pa + k * 7.0 * d for k in range(11)]
    drag(qtbot, viewport.plotter, path, release_modifier=CTRL)
    (t,) = rec["moved"][0]
    assert t[1] / 0.1 == pytest.approx(round(t[1] / 0.1), abs=1e-9) and t[1] > 0.05
    assert abs(rec["moving"][-2][0][1] - t[1]) < 0.1  # the unsnapped value was near
    drag(qtbot, viewport.plotter, path, release=False)
    qtbot.keyClick(viewport, Qt.Key.Key_Escape)
    assert rec["cancelled"] == [()]
    qtbot.mouseRelease(viewport.plotter, LEFT, NONE, QPoint(round(path[-1][0]),
                                                           round(path[-1][1])))
    assert len(rec["moved"]) == 1


def test_an_arrow_pointing_at_the_eye_is_hidden_and_not_picked(move, viewport, qtbot) -> None:
    c = move.centre
    cam = viewport.plotter.camera
    cam.focal_point = tuple(c)
    cam.position = tuple(c + np.array([0.0, 0.0, 3.0]))
    cam.up = (0.0, 1.0, 0.0)
    viewport.render()
    settle(qtbot)
    assert not move._shafts["z"].GetVisibility() and move._shafts["x"].GetVisibility()
    cam2 = viewport.camera_state()
    for p in move.arrows["z"]:
        assert move._hit(cam2.project(p[None])[0], cam2) != "z"


def test_a_controller_that_renders_on_each_update_draws_one_frame_per_move(rotate, viewport,
                                                                           qtbot) -> None:
    """The gizmo's own frame requests wait for the event loop and lapse when the controller's
    handler drew one (the gizmo updated first, as a controller does before the mesh)."""
    frames = []
    viewport.plotter.renderer.AddObserver("StartEvent", lambda *_: frames.append(1))

    def controller(axis: np.ndarray, angle: float) -> None:
        rotate.set_frame(rotate.centre, Rotation.from_rotvec(axis * angle).as_matrix())
        viewport.render()  # as Viewport.update_points does

    rotate.rotating.connect(controller)
    c_px, a0, r = _ring_start(rotate, viewport, "view")
    path = arc(c_px, r, a0, 40.0, steps=20)
    qtbot.mousePress(viewport.plotter, LEFT, NONE, QPoint(round(path[0][0]), round(path[0][1])))
    qtbot.wait(1)
    frames.clear()
    for x, y in path[1:]:
        qtbot.mouseMove(viewport.plotter, QPoint(round(x), round(y)))
        qtbot.wait(1)  # the event loop runs between mouse moves
    assert len(frames) == 20
    qtbot.mouseRelease(viewport.plotter, LEFT, NONE, QPoint(round(path[-1][0]),
                                                           round(path[-1][1])))


def test_the_guide_along_a_dragged_arrow_is_a_thin_line(move, viewport, qtbot) -> None:
    cam = viewport.camera_state()
    a, b = move.arrows["x"]
    pa, pb = cam.project(np.stack([(a + b) / 2, b]))
    d = (pb - pa) / np.linalg.norm(pb - pa)
    drag(qtbot, viewport.plotter, [pa + k * 6.0 * d for k in range(6)], release=False)
    img = viewport.screenshot().astype(int)
    red = np.abs(img - np.asarray(AXIS_COLORS[0]) * 255).max(axis=2) < 60
    cols = red.sum(axis=0)
    assert (cols > 0).sum() > 0.6 * img.shape[1]  # the guide crosses the view
    assert np.median(cols[cols > 0]) <= 4  # a line, not a band
    qtbot.keyClick(viewport, Qt.Key.Key_Escape)


def test_a_hidden_gizmo_lets_every_press_through(rotate, viewport, centre, qtbot) -> None:
    rec = Recorder(rotate, "rotated")
    c_px, a0, r = _ring_start(rotate, viewport, "view")
    path = arc(c_px, r, a0, 30.0, steps=8)
    rotate.set_frame(None)
    assert not rotate.visible and rotate.centre is None
    before = viewport.camera_state()
    drag(qtbot, viewport.plotter, path)
    assert not rec["drag_started"] and viewport.camera_state() != before  # the camera turned
    viewport.set_camera_state(before)
    rotate.set_frame(centre)
    drag(qtbot, viewport.plotter, path)
    assert rec["drag_started"] == [("view",)] and len(rec["rotated"]) == 1
    assert viewport.camera_state() == before


def test_ctrl_snaps_both_ground_coordinates_of_a_square_drag(move, viewport, qtbot) -> None:
    move.snap_step = 0.05
    rec = Recorder(move, "moved")
    start = viewport.camera_state().project(move.square).mean(axis=0)
    drag(qtbot, viewport.plotter, [start + k * np.array([-7.0, 5.0]) for k in range(11)],
         release_modifier=CTRL)
    (t,) = rec["moved"][0]
    assert t[1] == 0.0 and np.linalg.norm(t) > 0.05
    np.testing.assert_allclose(t[[0, 2]] / 0.05, np.round(t[[0, 2]] / 0.05), atol=1e-9)


def test_a_drag_whose_release_was_lost_ends_at_the_next_move(rotate, viewport, qtbot) -> None:
    """The button came up elsewhere (another window took the mouse): the next plain move
    cancels the drag, so that the presses that follow reach the camera again."""
    from PySide6.QtCore import QEvent, QPointF
    from PySide6.QtGui import QMouseEvent
    from PySide6.QtWidgets import QApplication

    rec = Recorder(rotate, "rotated")
    c_px, a0, r = _ring_start(rotate, viewport, "view")
    drag(qtbot, viewport.plotter, arc(c_px, r, a0, 20.0, steps=4), release=False)
    assert rotate.dragging == "view"
    pos = QPointF(30.0, 40.0)
    plain = QMouseEvent(QEvent.Type.MouseMove, pos, viewport.plotter.mapToGlobal(pos),
                        Qt.MouseButton.NoButton, Qt.MouseButton.NoButton, NONE)
    QApplication.sendEvent(viewport.plotter, plain)
    assert rotate.dragging is None and rec["cancelled"] == [()] and not rec["rotated"]
    qtbot.mouseRelease(viewport.plotter, LEFT, NONE, QPoint(30, 40))  # QTest's own state
    before = viewport.camera_state()
    drag(qtbot, viewport.plotter, [(30 + 10 * k, 40) for k in range(10)])
    assert viewport.camera_state().position != before.position


def test_the_dot_moves_the_root_in_the_view_plane_under_the_pointer(move, viewport,
                                                                    qtbot) -> None:
    rec = Recorder(move, "moved")
    cam = viewport.camera_state()
    c = move.centre
    start = np.round(cam.project(c[None])[0]) + np.array([1.0, -1.0])
    path = [start + k * np.array([8.0, -5.0]) for k in range(11)]
    qtbot.mouseMove(viewport.plotter, QPoint(round(start[0]), round(start[1])))
    qtbot.waitUntil(lambda: move.hovered == "view", timeout=2000)
    assert move._dot.prop.point_size > 8.0  # the hovered dot grows
    drag(qtbot, viewport.plotter, path)
    assert rec["drag_started"] == [("view",)]
    (t,) = rec["moved"][0]
    _, _, forward = cam.frame()
    assert abs(float(t @ forward)) < 1e-9
    p0 = cam.unproject_to_plane(start[None], point=c, normal=forward)[0]
    np.testing.assert_allclose(cam.project((p0 + t)[None])[0], path[-1], atol=1.0)
