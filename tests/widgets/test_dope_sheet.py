"""Dope sheet (:mod:`widgets.dope_sheet`): real mouse and key events move, scale, duplicate and
delete keys across joints, one ``edited`` signal per gesture, with the frames asked for."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QColor

from geometry.fcurve import BEZIER, timing_curve
from tests.gui.harness import shown
from widgets.dope_sheet import KEY_COLOR, SUMMARY, DopeSheet, key_shape

ROWS = {"hips": timing_curve([1, 21, 41], ["SINE_IN_OUT", "LINEAR", "CONSTANT"]),
        "spine": timing_curve([1, 21, 41], [BEZIER, "CUBIC_IN", "QUAD_OUT"]),
        "hand": timing_curve([1, 21, 41])}


def _sheet(qtbot) -> DopeSheet:
    ds = shown(qtbot, DopeSheet(), (800, 120))
    ds.set_rows(ROWS)
    ds.set_range(0, 50)
    ds.set_current_frame(1)
    return ds


def _drag(qtbot, ds: DopeSheet, a: QPoint, b: QPoint) -> None:
    qtbot.mousePress(ds, Qt.MouseButton.LeftButton, pos=a)
    for s in (0.25, 0.5, 0.75, 1.0):
        qtbot.mouseMove(ds, QPoint(round(a.x() + s * (b.x() - a.x())), a.y()
                                   + round(s * (b.y() - a.y()))))
    qtbot.mouseRelease(ds, Qt.MouseButton.LeftButton, pos=b)


def _frames(ds_or_sig) -> dict[str, list[float]]:
    return {n: c.frames.tolist() for n, c in ds_or_sig.items()}


def test_drag_one_joints_key_ten_frames(x_server, qtbot) -> None:
    ds = _sheet(qtbot)
    signals: list[dict] = []
    ds.edited.connect(signals.append)
    _drag(qtbot, ds, ds.key_pos("hand", 21), ds.key_pos("hand", 31))
    assert len(signals) == 1 and _frames(signals[0]) == {"hand": [1.0, 31.0, 41.0]}
    assert signals[0]["hand"].values.tolist() == [0.0, 1.0, 2.0]
    assert ds.rows["hips"] == ROWS["hips"] and ds.selected == {("hand", 1)}


def test_drag_a_summary_key_moves_every_joint(x_server, qtbot) -> None:
    ds = _sheet(qtbot)
    with qtbot.waitSignal(ds.edited) as sig:
        _drag(qtbot, ds, ds.key_pos(SUMMARY, 41), ds.key_pos(SUMMARY, 36))
    assert _frames(sig.args[0]) == {n: [1.0, 21.0, 36.0] for n in ROWS}
    # The interpolation travels with its key.
    assert sig.args[0]["spine"].keys[1].interpolation == "CUBIC_IN"


def test_scale_about_the_current_frame(x_server, qtbot) -> None:
    ds = _sheet(qtbot)
    qtbot.keyClick(ds, Qt.Key.Key_A)
    assert len(ds.selected) == 9
    qtbot.mouseMove(ds, ds.key_pos("hips", 40))  # (the first move only enters the widget)
    qtbot.mouseMove(ds, ds.key_pos("hips", 41))
    qtbot.keyClick(ds, Qt.Key.Key_S)
    assert ds.mode == "scale"
    with qtbot.assertNotEmitted(ds.edited):
        qtbot.mouseMove(ds, ds.key_pos("hips", 30))
        qtbot.mouseMove(ds, ds.key_pos("hips", 21))
    with qtbot.waitSignal(ds.edited) as sig:
        qtbot.mouseClick(ds, Qt.MouseButton.LeftButton, pos=ds.key_pos("hips", 21))
    assert _frames(sig.args[0]) == {n: [1.0, 11.0, 21.0] for n in ROWS}  # factor 1/2 about 1
    assert ds.mode is None


def test_shift_d_duplicates_and_esc_cancels(x_server, qtbot) -> None:
    ds = _sheet(qtbot)
    qtbot.mouseClick(ds, Qt.MouseButton.LeftButton, pos=ds.key_pos("spine", 21))
    assert ds.selected == {("spine", 1)}
    qtbot.keyClick(ds, Qt.Key.Key_D, Qt.KeyboardModifier.ShiftModifier)
    assert ds.mode == "grab"
    qtbot.mouseMove(ds, ds.key_pos("spine", 26))
    with qtbot.waitSignal(ds.edited) as sig:
        qtbot.keyClick(ds, Qt.Key.Key_Return)
    spine = sig.args[0]["spine"]
    assert set(sig.args[0]) == {"spine"}
    assert spine.frames.tolist() == [1.0, 21.0, 26.0, 41.0]
    assert spine.values.tolist() == [0.0, 1.0, 1.0, 2.0]  # the copy holds key-pose 1
    assert ds.selected == {("spine", 2)}
    # A grab cancelled with Esc emits nothing and leaves the keys.
    qtbot.keyClick(ds, Qt.Key.Key_G)
    qtbot.mouseMove(ds, ds.key_pos("spine", 35))
    with qtbot.assertNotEmitted(ds.edited):
        qtbot.keyClick(ds, Qt.Key.Key_Escape)
    assert ds.rows["spine"].frames.tolist() == [1.0, 21.0, 26.0, 41.0]


def test_box_select_a_column_and_delete(x_server, qtbot) -> None:
    ds = _sheet(qtbot)
    top = ds.key_pos(SUMMARY, 38) + QPoint(0, -5)
    bottom = ds.key_pos("spine", 44)  # summary and rows down to spine: every row on 41
    _drag(qtbot, ds, top, bottom)
    assert ds.selected == {(n, 2) for n in ROWS}
    with qtbot.waitSignal(ds.edited) as sig:
        qtbot.keyClick(ds, Qt.Key.Key_Delete)
    assert _frames(sig.args[0]) == {n: [1.0, 21.0] for n in ROWS}


def test_key_shapes_show_the_easing(x_server, qtbot) -> None:
    assert [key_shape(e) for e in ("SINE_IN_OUT", BEZIER, "CUBIC_IN", "QUAD_OUT", "LINEAR",
                                   "CONSTANT")] == ["diamond", "bezier", "in", "out", "circle",
                                                    "square"]
    ds = _sheet(qtbot)
    img = ds.grab().toImage()
    ratio = img.devicePixelRatio()

    def colour(p: QPoint) -> QColor:
        return img.pixelColor(round(p.x() * ratio), round(p.y() * ratio))

    square = ds.key_pos("hips", 41)  # CONSTANT: a square fills its corner
    diamond = ds.key_pos("hips", 1)  # SINE_IN_OUT: a diamond does not
    # A square's corner is lit, a diamond's bounding-box corner is the row's background.
    assert colour(square + QPoint(3, 3)).lightness() > 180
    assert colour(diamond + QPoint(4, 4)).lightness() < 80
    assert colour(diamond) == KEY_COLOR and colour(square) == KEY_COLOR
    text = ds.describe(sorted(ds.key_at(ds.key_pos(SUMMARY, 21))))
    assert text.splitlines() == ["frame 21", "hand: SINE_IN_OUT", "hips: LINEAR",
                                 "spine: CUBIC_IN"]
    assert np.isclose(ds.frame_at(ds.x_of_frame(17.0)), 17.0)
