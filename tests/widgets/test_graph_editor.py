"""Graph editor (:mod:`widgets.graph_editor`): real mouse and key events on its viewport; the
curves it emits are checked against the numbers the gestures ask for."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt

from geometry.fcurve import BEZIER, VECTOR, FCurve, timing_curve, value_curve
from tests.gui.harness import shown
from widgets.graph_editor import GraphEditor


def _editor(qtbot, curves: dict[str, FCurve]) -> GraphEditor:
    ed = shown(qtbot, GraphEditor(), (800, 500))
    ed.set_curves(curves)
    ed.frame_all()
    return ed


def _drag(qtbot, ed: GraphEditor, a: QPoint, b: QPoint, modifier=Qt.KeyboardModifier.NoModifier,
          ) -> None:
    vp = ed.viewport()
    qtbot.mousePress(vp, Qt.MouseButton.LeftButton, modifier, a)
    for s in (0.25, 0.5, 0.75, 1.0):
        qtbot.mouseMove(vp, QPoint(round(a.x() + s * (b.x() - a.x())),
                                   round(a.y() + s * (b.y() - a.y()))))
    qtbot.mouseRelease(vp, Qt.MouseButton.LeftButton, modifier, b)


def _bezier_y_at(ctrl: np.ndarray, frame: float) -> float:
    x = ctrl[:, 0]
    coeffs = [-x[0] + 3 * x[1] - 3 * x[2] + x[3], 3 * x[0] - 6 * x[1] + 3 * x[2],
              -3 * x[0] + 3 * x[1], x[0] - frame]
    t = next(r.real for r in np.roots(coeffs) if abs(r.imag) < 1e-9 and 0 <= r.real <= 1)
    y = ctrl[:, 1]
    return float((1 - t) ** 3 * y[0] + 3 * (1 - t) ** 2 * t * y[1] + 3 * (1 - t) * t**2 * y[2]
                 + t**3 * y[3])


def _two_curves() -> dict[str, FCurve]:
    return {"hips timing": timing_curve([1, 21, 41], [BEZIER] * 3),
            "location x": value_curve([1, 21, 41], [0.0, 2.0, 1.0], [BEZIER] * 3)}


def test_dragging_a_key_ten_frames_right(x_server, qtbot) -> None:
    ed = _editor(qtbot, _two_curves())
    a, b = ed.view_pos(21, 2.0), ed.view_pos(31, 2.0)
    assert a.y() == b.y() and b.x() - a.x() > 100
    previews: list[dict] = []
    ed.previewed.connect(previews.append)
    with qtbot.waitSignal(ed.edited) as sig:
        _drag(qtbot, ed, a, b)
    (got,) = sig.args
    assert set(got) == {"location x"}
    curve = got["location x"]
    assert curve.frames.tolist() == [1.0, 31.0, 41.0]
    assert curve.values.tolist() == [0.0, 2.0, 1.0]
    assert len(previews) >= 3 and previews[-1]["location x"] == curve
    assert ed.curves["location x"] == curve and ed.curves["hips timing"] == _two_curves()[
        "hips timing"]
    assert ed.selected == {("location x", 1)}


def test_snap_off_and_value_drag(x_server, qtbot) -> None:
    ed = _editor(qtbot, _two_curves())
    ed.snap = False
    a, b = ed.view_pos(41, 1.0), ed.view_pos(41, 1.0) + QPoint(7, -40)
    with qtbot.waitSignal(ed.edited) as sig:
        _drag(qtbot, ed, a, b)
    key = sig.args[0]["location x"].keys[2]
    want = np.array(ed.data_at(b)) - ed.data_at(a) + (41, 1.0)
    assert key.frame == pytest.approx(want[0], abs=1e-9) and key.frame != round(key.frame)
    assert key.value == pytest.approx(want[1], abs=1e-9) and key.value > 1.0


def test_handle_drag_gives_the_bezier_in_between(x_server, qtbot) -> None:
    ed = _editor(qtbot, {"hand timing": timing_curve([0, 20], [BEZIER, BEZIER])})
    key = ed.curves["hand timing"].keys[0]
    a = ed.view_pos(*key.right)
    b = ed.view_pos(12, 0.7)
    with qtbot.waitSignal(ed.edited) as sig:
        _drag(qtbot, ed, a, b)
    curve = sig.args[0]["hand timing"]
    hx, hy = curve.keys[0].right
    want = ed.data_at(b)
    assert hx == pytest.approx(want[0], abs=1e-9) and hy == pytest.approx(want[1], abs=1e-9)
    assert curve.keys[0].handle_type == "ALIGNED"
    ctrl = np.array([[0, 0], [hx, hy], list(curve.keys[1].left), [20, 1]], float)
    w = curve.evaluate(10.0)
    assert w == pytest.approx(_bezier_y_at(ctrl, 10.0), abs=1e-9)
    assert abs(w - 0.5) > 0.05  # the drag moved the in-between
    # The left handle stayed aligned with the dragged one through the key.
    lx, ly = curve.keys[0].left
    assert (0 - ly) / (0 - lx) == pytest.approx(hy / hx)


def test_box_select_then_v_menu_sets_vector_handles(x_server, qtbot) -> None:
    ed = _editor(qtbot, _two_curves())
    top_left = ed.view_pos(-3, 2.5)
    bottom_right = ed.view_pos(25, 1.5)  # around location x's key at (21, 2) only
    _drag(qtbot, ed, top_left, bottom_right)
    assert ed.selected == {("location x", 1)}
    _drag(qtbot, ed, ed.view_pos(-3, 0.4), ed.view_pos(25, -0.4),
          Qt.KeyboardModifier.ShiftModifier)
    assert ed.selected == {("location x", 1), ("location x", 0), ("hips timing", 0)}
    qtbot.keyClick(ed, Qt.Key.Key_V)
    menu = ed.menu
    assert menu is not None
    qtbot.waitExposed(menu)
    with qtbot.waitSignal(ed.edited) as sig:
        qtbot.keyClick(menu, Qt.Key.Key_Down)
        qtbot.keyClick(menu, Qt.Key.Key_Down)
        qtbot.keyClick(menu, Qt.Key.Key_Return)
    got = sig.args[0]
    assert set(got) == {"location x", "hips timing"}
    loc = got["location x"]
    assert [k.handle_type for k in loc.keys] == [VECTOR, VECTOR, "AUTO_CLAMPED"]
    # A vector handle points a third of the way to its neighbour.
    assert loc.keys[1].left == pytest.approx((21 - 20 / 3, 2 - 2 / 3))


def test_framing_and_delete(x_server, qtbot) -> None:
    ed = _editor(qtbot, _two_curves())
    qtbot.mouseClick(ed.viewport(), Qt.MouseButton.LeftButton, pos=ed.view_pos(41, 1.0))
    assert ed.selected == {("location x", 2)}
    qtbot.keyClick(ed, Qt.Key.Key_Period, Qt.KeyboardModifier.KeypadModifier)
    c = ed.view_pos(41, 1.0)
    centre = ed.viewport().rect().center()
    assert abs(c.x() - centre.x()) <= 2 and abs(c.y() - centre.y()) <= 2
    assert ed.view_pos(1, 0).x() < 0  # zoomed onto the one key: the first is off screen
    qtbot.keyClick(ed, Qt.Key.Key_Home)
    rect = ed.viewport().rect()
    for curve in ed.curves.values():
        for k in curve.keys:
            assert rect.contains(ed.view_pos(k.frame, k.value))
    with qtbot.waitSignal(ed.edited) as sig:
        qtbot.keyClick(ed, Qt.Key.Key_X)
    assert sig.args[0]["location x"].frames.tolist() == [1.0, 21.0]
    assert ed.selected == frozenset()


def test_guides_are_drawn_and_not_picked(x_server, qtbot) -> None:
    from PySide6.QtGui import QColor

    ed = _editor(qtbot, _two_curves())
    xs = np.linspace(0, 40, 81)
    ed.set_guides({"hips rot x": (xs, np.full(81, 1.5))}, {"hips rot x": QColor(255, 0, 255)})
    img = ed.viewport().grab().toImage()
    r = img.devicePixelRatio()
    hits = 0
    for f in range(2, 40, 2):
        p = ed.view_pos(f, 1.5)
        near = [img.pixelColor(round(p.x() * r), round((p.y() + dy) * r)) for dy in (-1, 0, 1)]
        hits += any(c.red() > 150 and c.blue() > 150 and c.green() < 120 for c in near)
    assert hits >= 6  # a dashed magenta line along value 1.5
    qtbot.mouseClick(ed.viewport(), Qt.MouseButton.LeftButton, pos=ed.view_pos(10, 1.5))
    assert ed.selected == frozenset()


def test_wheel_zooms_about_the_cursor_and_middle_drag_pans(x_server, qtbot) -> None:
    from PySide6.QtCore import QPointF
    from PySide6.QtGui import QWheelEvent
    from PySide6.QtWidgets import QApplication

    ed = _editor(qtbot, _two_curves())
    vp = ed.viewport()
    at = QPoint(300, 200)
    under = ed.data_at(at)
    width = ed.visible_rect().width()
    wheel = QWheelEvent(QPointF(at), QPointF(vp.mapToGlobal(at)), QPoint(), QPoint(0, 120),
                        Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier,
                        Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(vp, wheel)
    assert ed.visible_rect().width() == pytest.approx(width / 1.15, rel=1e-6)
    px, py = width / vp.width(), ed.visible_rect().height() / vp.height()  # one pixel
    (fx, vx), (f0, v0) = ed.data_at(at), under
    assert abs(fx - f0) <= px and abs(vx - v0) <= 1.2 * py  # the point under the cursor stays
    before = ed.data_at(QPoint(400, 250))
    qtbot.mousePress(vp, Qt.MouseButton.MiddleButton, pos=QPoint(400, 250))
    qtbot.mouseMove(vp, QPoint(450, 250))
    qtbot.mouseMove(vp, QPoint(500, 250))
    qtbot.mouseRelease(vp, Qt.MouseButton.MiddleButton, pos=QPoint(500, 250))
    after = ed.data_at(QPoint(500, 250))  # the point grabbed follows the cursor
    assert abs(after[0] - before[0]) <= px and abs(after[1] - before[1]) <= 1.2 * py


def test_t_menu_sets_linear_interpolation(x_server, qtbot) -> None:
    ed = _editor(qtbot, _two_curves())
    qtbot.mouseClick(ed.viewport(), Qt.MouseButton.LeftButton, pos=ed.view_pos(21, 2.0))
    qtbot.keyClick(ed, Qt.Key.Key_T)
    menu = ed.menu
    qtbot.waitExposed(menu)
    with qtbot.waitSignal(ed.edited) as sig:
        for _ in range(2):  # Constant, Linear
            qtbot.keyClick(menu, Qt.Key.Key_Down)
        qtbot.keyClick(menu, Qt.Key.Key_Return)
    curve = sig.args[0]["location x"]
    assert curve.keys[1].interpolation == "LINEAR"
    assert curve.evaluate(31.0) == pytest.approx(1.5, abs=1e-12)  # half way from 2 to 1


def test_snap_puts_the_pressed_key_on_a_whole_frame(x_server, qtbot) -> None:
    curves = {"c": value_curve([1.4, 20.0], [0.0, 1.0], [BEZIER] * 2)}
    ed = _editor(qtbot, curves)
    with qtbot.waitSignal(ed.edited) as sig:
        _drag(qtbot, ed, ed.view_pos(1.4, 0.0), ed.view_pos(6.3, 0.0))
    assert sig.args[0]["c"].frames.tolist() == [6.0, 20.0]
