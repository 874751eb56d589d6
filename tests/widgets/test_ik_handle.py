"""The IK drag handle and the pin markers on the demo character, with real mouse events."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt

from tests.gui.harness import settle
from tests.widgets.tool_events import LEFT, NONE, Recorder, drag
from widgets.ik_handle import IKHandle
from widgets.pin_markers import PIN_SIZE_PX, PinMarkers


@pytest.fixture
def joints(demo_loaded) -> np.ndarray:
    """Stand-ins for a rig's joints: the hands' and the feet's extreme vertices, the head's top."""
    v = demo_loaded.mesh.vertices
    lo_y = v[:, 1] < np.percentile(v[:, 1], 2)
    feet = v[lo_y]
    return np.stack([v[np.argmax(v[:, 0])], v[np.argmin(v[:, 0])], v[np.argmax(v[:, 1])],
                     feet[np.argmax(feet[:, 0])], feet[np.argmin(feet[:, 0])]])


@pytest.fixture
def ik(viewport, joints, qtbot) -> Iterator[IKHandle]:
    h = IKHandle(viewport)
    h.set_joints(joints, candidates=[0, 1, 3, 4])  # hands and feet; not the head
    settle(qtbot)
    yield h
    h.close()


def test_the_released_target_is_on_the_view_plane_under_the_pointer(ik, viewport, joints,
                                                                     qtbot) -> None:
    rec = Recorder(ik, "target_moved", "target_released")
    cam = viewport.camera_state()
    start = cam.project(joints[[0]])[0] + [2.0, -1.0]  # a press near the right hand
    path = [start + k * np.array([-6.0, 9.0]) for k in range(9)]
    drag(qtbot, viewport.plotter, path)
    assert rec["drag_started"] == [(0,)]
    assert len(rec["target_moved"]) == 8 and len(rec["target_released"]) == 1
    joint, target = rec["target_released"][0]
    assert joint == 0
    _, _, forward = cam.frame()
    scale = float(np.linalg.norm(np.ptp(joints, axis=0)))
    assert abs(float((target - joints[0]) @ forward)) < 1e-9 * scale
    np.testing.assert_allclose(cam.project(target[None])[0], np.round(path[-1]), atol=1.0)
    np.testing.assert_allclose(rec["target_moved"][-1][1], target)
    assert viewport.camera_state() == cam  # the press went to the handle, not the camera


def test_only_the_candidates_are_picked(ik, viewport, joints, qtbot) -> None:
    rec = Recorder(ik, "target_released")
    cam = viewport.camera_state()
    head = cam.project(joints[[2]])[0]
    drag(qtbot, viewport.plotter, [head + np.array([k * 5.0, 0.0]) for k in range(6)])
    assert not rec["drag_started"] and not rec["target_released"]
    assert viewport.camera_state() != cam  # the camera turned instead


def test_a_drag_the_caller_starts_and_esc(ik, viewport, joints, qtbot) -> None:
    """A controller that picked the head itself on a press starts the drag; Esc cancels it."""
    from PySide6.QtCore import QEvent, QObject

    class Controller(QObject):
        def eventFilter(self, obj: QObject, event: QEvent) -> bool:
            if event.type() == QEvent.Type.MouseButtonPress and ik.dragging is None:
                ik.start_drag(2, (event.position().x(), event.position().y()))
                return True
            return False

    controller = Controller()
    viewport.plotter.installEventFilter(controller)  # runs before the handle's own filter
    rec = Recorder(ik, "target_moved", "target_released")
    cam = viewport.camera_state()
    head = cam.project(joints[[2]])[0]
    qtbot.mousePress(viewport.plotter, LEFT, NONE, QPoint(round(head[0]), round(head[1])))
    viewport.plotter.removeEventFilter(controller)
    assert rec["drag_started"] == [(2,)] and ik.dragging == 2
    for k in range(1, 5):
        qtbot.mouseMove(viewport.plotter, QPoint(round(head[0]) + 8 * k, round(head[1])))
    assert len(rec["target_moved"]) == 4
    assert ik.target is not None
    np.testing.assert_allclose(cam.project(ik.target[None])[0],
                               [round(head[0]) + 32, round(head[1])], atol=1.0)
    qtbot.keyClick(viewport, Qt.Key.Key_Escape)
    assert rec["cancelled"] == [()] and ik.dragging is None and ik.target is None
    qtbot.mouseRelease(viewport.plotter, LEFT, NONE, QPoint(round(head[0]) + 32,
                                                           round(head[1])))
    assert not rec["target_released"]
    with pytest.raises(ValueError, match="joint 9"):
        ik.start_drag(9, head)


def test_hovering_a_candidate_rings_it(ik, viewport, joints, qtbot) -> None:
    cam = viewport.camera_state()
    foot = cam.project(joints[[3]])[0]
    qtbot.mouseMove(viewport.plotter, QPoint(round(foot[0]) + 3, round(foot[1])))
    qtbot.waitUntil(lambda: ik.hovered == 3, timeout=2000)
    assert ik._ring.GetVisibility()
    img = viewport.screenshot()
    ring = np.asarray(ik._ring.mapper.dataset.points, dtype=np.float64)
    rgb = np.array([img[round(y), round(x)] for x, y in cam.project(ring)[::4]],
                   dtype=int)
    yellow = (rgb[:, 0] > 200) & (rgb[:, 1] > 170) & (rgb[:, 2] < 120)
    assert yellow.mean() >= 0.6, rgb


# --------------------------------------------------------------------------- pins


def _orange(img: np.ndarray) -> np.ndarray:
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 170) & (g > 50) & (g < 190) & (b < 80) & (r - g > 60)


def test_pins_are_orange_cubes_of_a_constant_screen_size(viewport, joints, qtbot) -> None:
    feet = joints[[3, 4]]

    def blobs(img: np.ndarray) -> list[np.ndarray]:
        """The orange pixels around each foot (the axes' orange X in the corner is far)."""
        mask = _orange(img)
        out = []
        for x, y in viewport.camera_state().project(feet):
            x0, y0 = round(x), round(y)
            out.append(np.argwhere(mask[y0 - 15:y0 + 16, x0 - 15:x0 + 16]))
        return out

    assert all(len(b) == 0 for b in blobs(viewport.screenshot()))
    pins = PinMarkers(viewport)
    pins.set_pins(feet)
    settle(qtbot)
    np.testing.assert_allclose(pins.positions, feet)
    found = blobs(viewport.screenshot())
    widths = [float(np.ptp(b[:, 1]) + 1) for b in found]
    for b, w in zip(found, widths):
        assert len(b) > 40
        assert PIN_SIZE_PX * 0.8 <= w <= PIN_SIZE_PX * 1.8  # a cube seen at an angle is wider
    viewport.plotter.camera.Dolly(0.6)  # farther: the character shrinks, the pins do not
    viewport.plotter.renderer.ResetCameraClippingRange()
    viewport.render()
    zoomed = [float(np.ptp(b[:, 1]) + 1) for b in blobs(viewport.screenshot())]
    np.testing.assert_allclose(zoomed, widths, atol=2.0)
    pins.set_pins(None)
    assert not pins.layer.shown
    assert all(len(b) == 0 for b in blobs(viewport.screenshot()))
    pins.close()
