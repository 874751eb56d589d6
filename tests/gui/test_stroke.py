"""Strokes drawn with qtbot mouse events over the real viewport of the main window."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPoint, Qt

from app.main_window import Mode
from geometry.camera import CameraState

LEFT = Qt.MouseButton.LeftButton


def drag(qtbot, widget, points: list[tuple[int, int]]) -> None:
    """Press at the first point, move through the others, release at the last."""
    qtbot.mousePress(widget, LEFT, pos=QPoint(*points[0]))
    for p in points[1:]:
        qtbot.mouseMove(widget, pos=QPoint(*p))
    qtbot.mouseRelease(widget, LEFT, pos=QPoint(*points[-1]))


def arc(n: int = 25) -> list[tuple[int, int]]:
    t = np.linspace(0.0, 1.0, n)
    return [(int(120 + 260 * s), int(300 - 160 * np.sin(np.pi * s))) for s in t]


def test_sketch_stroke_emits_points_and_keeps_the_camera(window, qtbot) -> None:
    window.act_sketch.trigger()
    assert window.mode is Mode.SKETCH
    overlay = window.viewport.strokes
    cam_before = window.viewport.camera_state()
    vtk_before = window.viewport.plotter.camera.position
    path = arc()
    with qtbot.waitSignal(overlay.stroke_finished) as sig:
        drag(qtbot, overlay, path)
    points, camera = sig.args
    assert isinstance(points, np.ndarray) and points.dtype == np.float64
    assert points.shape == (len(path), 2)
    np.testing.assert_allclose(points[0], path[0], atol=1.0)
    np.testing.assert_allclose(points[-1], path[-1], atol=1.0)
    np.testing.assert_allclose(points, np.array(path, float), atol=1.0)
    assert isinstance(camera, CameraState) and camera == cam_before
    assert window.viewport.camera_state() == cam_before
    assert window.viewport.plotter.camera.position == vtk_before
    assert window.sketch_controller.last_stroke is not None
    assert len(window.sketch_controller.last_stroke.points) == len(path)


def test_the_same_drag_in_navigate_mode_orbits_the_camera(window, qtbot) -> None:
    # the camera check above can fail: a drag that reaches VTK moves it
    cam_before = window.viewport.camera_state()
    with qtbot.assertNotEmitted(window.viewport.strokes.stroke_finished):
        drag(qtbot, window.viewport.plotter, arc())
    assert window.viewport.camera_state().position != cam_before.position


def test_escape_cancels_a_stroke(window, qtbot) -> None:
    window.set_mode(Mode.SKETCH)
    overlay = window.viewport.strokes
    path = arc()
    qtbot.mousePress(overlay, LEFT, pos=QPoint(*path[0]))
    for p in path[1:10]:
        qtbot.mouseMove(overlay, pos=QPoint(*p))
    assert overlay.drawing and len(overlay.current_points()) == 10
    with qtbot.waitSignal(overlay.stroke_cancelled), qtbot.assertNotEmitted(
        overlay.stroke_finished
    ):
        qtbot.keyClick(overlay, Qt.Key.Key_Escape)
        for p in path[10:]:
            qtbot.mouseMove(overlay, pos=QPoint(*p))
        qtbot.mouseRelease(overlay, LEFT, pos=QPoint(*path[-1]))
    assert not overlay.drawing and overlay.shown_points() is None


def test_a_click_is_not_a_stroke(window, qtbot) -> None:
    window.set_mode(Mode.SKETCH)
    overlay = window.viewport.strokes
    with qtbot.assertNotEmitted(overlay.stroke_finished):
        qtbot.mouseClick(overlay, LEFT, pos=QPoint(200, 200))
        drag(qtbot, overlay, [(200, 200), (201, 201)])  # a jitter of 1.4 px
    assert overlay.shown_points() is None


def test_leaving_sketch_mode_cancels_and_restores_navigation(window, qtbot) -> None:
    window.set_mode(Mode.SKETCH)
    overlay = window.viewport.strokes
    qtbot.mousePress(overlay, LEFT, pos=QPoint(100, 100))
    qtbot.mouseMove(overlay, pos=QPoint(150, 150))
    with qtbot.waitSignal(overlay.stroke_cancelled):
        window.act_navigate.trigger()
    assert window.mode is Mode.NAVIGATE and not overlay.active
    assert overlay.testAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents)
    assert window.act_navigate.isChecked() and not window.act_sketch.isChecked()
