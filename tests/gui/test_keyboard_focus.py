"""Keyboard, mouse wheel and focus as on a desktop: no shortcut bound twice in one scope, the
timeline's fields hand the keys back to the 3D view, a wheel over a dock scrolls it, and the
progress dialog cancels only by its button or Esc and shows its title and label whole."""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import replace

import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QAction, QFont, QFontMetrics, QGuiApplication, QKeySequence, QWheelEvent
from PySide6.QtWidgets import (
    QAbstractSpinBox,
    QApplication,
    QComboBox,
    QDialog,
    QDockWidget,
    QLabel,
    QMenu,
    QMenuBar,
    QPushButton,
    QSlider,
    QSpinBox,
    QToolBar,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

from app.commands.key_commands import key_at
from app.controllers.worker import run_with_progress
from tests.gui.harness import activate, settle

WINDOW_WIDE = (Qt.ShortcutContext.WindowShortcut, Qt.ShortcutContext.ApplicationShortcut)


# -- 1. every shortcut once per scope --------------------------------------------------------------
def _menu_actions(menu: QMenu) -> Iterator[QAction]:
    for act in menu.actions():
        yield act
        if act.menu() is not None:
            yield from _menu_actions(act.menu())


def _every_action(w) -> list[QAction]:
    """Every QAction of the window: menus and submenus, toolbars (and their buttons), docks'
    toggles and actions, every widget's actions, the controllers' attributes, the QObject tree."""
    found: dict[int, QAction] = {}
    candidates: list[QAction] = []
    for top in w.menuBar().actions():
        candidates.append(top)
        if top.menu() is not None:
            candidates.extend(_menu_actions(top.menu()))
    for tb in w.findChildren(QToolBar):
        candidates.extend(tb.actions())
        candidates.extend(b.defaultAction() for b in tb.findChildren(QToolButton)
                          if b.defaultAction() is not None)
    for dock in w.findChildren(QDockWidget):
        candidates.append(dock.toggleViewAction())
    for widget in (w, *w.findChildren(QWidget)):
        candidates.extend(widget.actions())
    candidates.extend(w.findChildren(QAction))
    for name in dir(w):
        if name.endswith("_controller"):
            for value in vars(getattr(w, name)).values():
                if isinstance(value, QAction):
                    candidates.append(value)
                elif isinstance(value, dict):
                    candidates.extend(v for v in value.values() if isinstance(v, QAction))
    for act in candidates:
        found[id(act)] = act
    return list(found.values())


def _scope(act: QAction) -> list[QWidget] | None:
    """Where a shortcut can fire: None for the whole window, else the widgets (with their
    children) it is added to; a menu only counts while it is open (Qt's shortcut matcher)."""
    if act.shortcutContext() in WINDOW_WIDE:
        return None
    return [o for o in act.associatedObjects()
            if isinstance(o, QWidget) and not isinstance(o, QMenu | QMenuBar)]


def _overlap(a: QAction, b: QAction) -> bool:
    sa, sb = _scope(a), _scope(b)
    if sa is None or sb is None:
        return True
    return any(x is y or x.isAncestorOf(y) or y.isAncestorOf(x) for x in sa for y in sb)


def test_no_two_actions_share_a_shortcut_where_both_can_fire(trex, qtbot) -> None:
    w = trex
    w.rig_panel.show()  # the rig stage's dock, as Rig > Bind Skin shows it
    settle(qtbot)
    actions = _every_action(w)
    names = {a.text().replace("&", "") for a in actions}
    # rig-only and stage actions are there (a rigged character is loaded)
    assert {"Extract Skeleton", "Bind Skin", "Insert Key", "Export glTF with Corrective Shapes…",
            "Tilt Up", "Select Region", "Next Key"} <= names
    keyed = [(a, s) for a in actions for s in a.shortcuts() if not s.isEmpty()]
    assert len(keyed) > 40
    clashes = []
    for i, (a, sa) in enumerate(keyed):
        for b, sb in keyed[i + 1:]:
            if a is not b and sa.matches(sb) == QKeySequence.SequenceMatch.ExactMatch \
                    and _overlap(a, b):
                clashes.append(f"{sa.toString()}: {a.text()!r} and {b.text()!r}")
    assert clashes == []
    # the checker sees a clash when there is one: a second window-wide Ctrl+S
    extra = QAction("Clash", w)
    extra.setShortcut(QKeySequence("Ctrl+S"))
    w.addAction(extra)
    assert _overlap(extra, w.project_controller.act_save)
    # ... and keys shared by the 3D view and the timeline dock are not one
    assert not _overlap(w.skeleton_controller.act_xray, w.animation_controller.act_delete_tl)


def test_extract_skeleton_and_corrective_export_have_their_own_keys(trex, qtbot) -> None:
    w = trex
    activate(qtbot, w)
    w.viewport.setFocus()
    settle(qtbot)
    qtbot.keyClick(w.viewport, Qt.Key.Key_I)  # a key: the corrective export needs one
    assert w.interchange_controller.act_export_corrected.isEnabled()
    extract = w.skeleton_controller.act_extract.shortcut()
    corrective = w.interchange_controller.act_export_corrected.shortcut()
    assert not extract.isEmpty() and not corrective.isEmpty() and extract != corrective
    seen: list[str] = []
    for act, name in ((w.skeleton_controller.act_extract, "extract"),
                      (w.interchange_controller.act_export_corrected, "corrective")):
        act.triggered.disconnect()  # record the trigger instead of extracting / a file dialog
        act.triggered.connect(lambda _checked=False, name=name: seen.append(name))
    for seq in (extract, corrective):
        combo = seq[0]
        qtbot.keyClick(w.viewport, combo.key(), combo.keyboardModifiers())
        settle(qtbot, 5)
    assert seen == ["extract", "corrective"]


# -- 2. the timeline's fields give the keys back -------------------------------------------------
def _focus() -> QWidget | None:
    return QApplication.focusWidget()


def _type(qtbot, text: str) -> None:
    for ch in text:
        qtbot.keyClicks(_focus(), ch)


def _press(qtbot, key: Qt.Key) -> None:
    qtbot.keyClick(_focus(), key)
    settle(qtbot, 5)


def _click_into(qtbot, spin: QAbstractSpinBox) -> None:
    """A click on a spin box's text, then select it all as a double-click would."""
    edit = spin.lineEdit()
    qtbot.mouseClick(edit, Qt.MouseButton.LeftButton, pos=QPoint(4, edit.height() // 2))
    qtbot.keyClick(edit, Qt.Key.Key_A, Qt.KeyboardModifier.ControlModifier)
    assert spin.hasFocus()


@pytest.fixture
def keyed(trex, qtbot):
    w = trex
    w.rig_panel.show()
    activate(qtbot, w)
    w.viewport.setFocus()
    settle(qtbot)
    return w


def test_frame_typed_then_enter_then_i_keys_that_frame(keyed, qtbot) -> None:
    w = keyed
    tl = w.timeline_dock.timeline
    _click_into(qtbot, tl.frame_spin)
    _type(qtbot, "30")
    assert tl.frame_spin.lineEdit().text() == "30"  # typing a digit goes into the field
    assert w.document.state.timeline.current == 1
    _press(qtbot, Qt.Key.Key_Return)
    assert w.document.state.timeline.current == 30
    assert w.viewport.isAncestorOf(_focus()) or _focus() is w.viewport
    _press(qtbot, Qt.Key.Key_I)
    assert key_at(w.document.state.keys, 30) is not None
    assert w.document.state.key_frames() == (30,)


def test_escape_in_a_timeline_field_drops_the_typing_and_gives_the_view_the_keys(
        keyed, qtbot) -> None:
    w = keyed
    tl = w.timeline_dock.timeline
    for spin, typed in ((tl.end_spin, "77"), (tl.fps_spin, "12")):
        before = w.document.state.timeline
        _click_into(qtbot, spin)
        _type(qtbot, typed)
        _press(qtbot, Qt.Key.Key_Escape)
        assert w.document.state.timeline == before
        assert not spin.hasFocus()
        assert w.viewport.isAncestorOf(_focus()) or _focus() is w.viewport
    _press(qtbot, Qt.Key.Key_I)
    assert w.document.state.key_frames() == (1,)


def test_start_and_fps_fields_hand_back_on_enter(keyed, qtbot) -> None:
    w = keyed
    tl = w.timeline_dock.timeline
    _click_into(qtbot, tl.start_spin)
    _type(qtbot, "5")
    _press(qtbot, Qt.Key.Key_Enter)  # the keypad's Enter
    assert w.document.state.timeline.start == 5
    assert not tl.start_spin.hasFocus()
    _click_into(qtbot, tl.fps_spin)
    _type(qtbot, "30")
    _press(qtbot, Qt.Key.Key_Return)
    assert w.document.state.timeline.fps == 30.0
    assert w.viewport.isAncestorOf(_focus()) or _focus() is w.viewport


def test_a_spin_box_being_typed_in_keeps_its_keys(keyed, qtbot) -> None:
    w = keyed
    tl = w.timeline_dock.timeline
    _click_into(qtbot, tl.frame_spin)
    _type(qtbot, "4")
    _press(qtbot, Qt.Key.Key_I)  # typing: the field has the keys (a spin box drops a letter)
    _press(qtbot, Qt.Key.Key_Space)
    _type(qtbot, "2")
    assert tl.frame_spin.lineEdit().text() == "42"
    assert w.document.state.key_frames() == () and not tl.playing
    _press(qtbot, Qt.Key.Key_Return)
    assert w.document.state.timeline.current == 42


def test_a_focused_spin_box_not_being_typed_in_lets_the_shortcuts_through(keyed, qtbot) -> None:
    w = keyed
    tl = w.timeline_dock.timeline
    w.document.apply(timeline=replace(w.document.state.timeline, current=12))
    spin = w.rig_panel.influences_spin
    # the up arrow of the spin box: it takes the focus, nobody is typing
    qtbot.mouseClick(spin, Qt.MouseButton.LeftButton,
                     pos=QPoint(spin.width() - 6, spin.height() // 4))
    settle(qtbot, 5)
    assert spin.hasFocus() and spin.value() == 5
    _press(qtbot, Qt.Key.Key_I)
    assert w.document.state.key_frames() == (12,)
    _press(qtbot, Qt.Key.Key_Up)  # its own keys stay its own
    assert spin.value() == 6
    _press(qtbot, Qt.Key.Key_Space)
    assert tl.playing
    _press(qtbot, Qt.Key.Key_Space)
    assert not tl.playing


def test_i_keys_with_the_focus_in_the_bone_list(keyed, qtbot) -> None:
    w = keyed
    panel = w.rig_panel
    lst = panel.bone_list
    rect = lst.visualItemRect(lst.item(2))
    qtbot.mouseClick(lst.viewport(), Qt.MouseButton.LeftButton, pos=rect.center())
    settle(qtbot, 5)
    assert panel.selected_bone == 2  # a new bone gives the view the keys (arrows turn it) ...
    qtbot.mouseClick(lst.viewport(), Qt.MouseButton.LeftButton, pos=rect.center())
    settle(qtbot, 5)
    assert lst.hasFocus()  # ... a click on the selected one leaves them in the list
    w.timeline_dock.timeline.slider.setValue(20)
    settle(qtbot, 5)
    _press(qtbot, Qt.Key.Key_I)
    assert w.document.state.key_frames() == (20,)
    assert lst.hasFocus()
    _press(qtbot, Qt.Key.Key_Space)
    assert w.timeline_dock.timeline.playing
    _press(qtbot, Qt.Key.Key_Space)
    assert not w.timeline_dock.timeline.playing
    _press(qtbot, Qt.Key.Key_I)  # again on the key: replaces it, still one key
    qtbot.keyClick(_focus(), Qt.Key.Key_I, Qt.KeyboardModifier.AltModifier)
    settle(qtbot, 5)
    assert w.document.state.key_frames() == ()


# -- 3. the wheel over a dock scrolls it ----------------------------------------------------------
def _wheel(widget: QWidget, pos: QPoint, steps: int = -1) -> None:
    """A mouse wheel turn of ``steps`` notches (negative: towards the user) over ``pos`` of
    ``widget``, delivered as Qt delivers the window system's: to the widget under the pointer,
    then to its parents while none accepts it (Qt does not pass on a wheel a program sends)."""
    glob = widget.mapToGlobal(pos)
    target = QApplication.widgetAt(glob)
    assert target is not None and (target is widget or widget.isAncestorOf(target)), target
    while target is not None:
        local = target.mapFromGlobal(glob)
        ev = QWheelEvent(QPointF(local), QPointF(glob), QPoint(), QPoint(0, 120 * steps),
                         Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier,
                         Qt.ScrollPhase.NoScrollPhase, False)
        QApplication.sendEvent(target, ev)
        if ev.isAccepted() or target.isWindow():
            return
        target = target.parentWidget()


def _center(w: QWidget) -> QPoint:
    return QPoint(w.width() // 2, w.height() // 2)


def test_wheel_over_the_rig_dock_scrolls_it_and_leaves_its_fields(keyed, qtbot) -> None:
    w = keyed
    w.resize(800, 480)  # a dock taller than the window's room: it scrolls
    settle(qtbot, 50)
    panel = w.rig_panel
    bar = panel.widget().verticalScrollBar()
    assert bar.maximum() > 0
    combo, spin = panel.method_combo, panel.bones_spin
    slider = panel.rotation_sliders[0]
    panel.select_bone(2)
    before = (combo.currentIndex(), spin.value(), slider.value())
    # down over the fields at the top, up over a slider at the bottom
    for field, start, steps in ((combo, 0, -1), (spin, 0, -1), (slider, bar.maximum(), 1)):
        assert field.focusPolicy() == Qt.FocusPolicy.StrongFocus
        bar.setValue(start)
        settle(qtbot, 5)
        _wheel(field, _center(field), steps)
        settle(qtbot, 5)
        assert (bar.value() - start) * steps < 0, field  # the dock scrolled
        assert not field.hasFocus()
    assert (combo.currentIndex(), spin.value(), slider.value()) == before
    assert w.rig_panel.method() == "domain"
    # with the focus (a click, Tab) the field takes the wheel
    panel.widget().ensureWidgetVisible(spin)
    spin.setFocus(Qt.FocusReason.TabFocusReason)
    settle(qtbot, 5)
    _wheel(spin, _center(spin), 1)
    assert spin.value() == before[1] + 1


def test_wheel_leaves_the_deformation_dock_and_later_dialogs_alone(keyed, qtbot) -> None:
    w = keyed
    deform = w.deform_controller.panel
    w.tabifyDockWidget(w.rig_panel, deform)
    deform.show()
    deform.raise_()
    settle(qtbot, 30)
    fields = [deform.method, deform.iterations, deform.lam, deform.coarse, deform.region]
    before = [f.currentIndex() if isinstance(f, QComboBox) else f.value() for f in fields]
    for f in fields:
        _wheel(f, _center(f), 1)
        _wheel(f, _center(f), -1)
    settle(qtbot, 5)
    after = [f.currentIndex() if isinstance(f, QComboBox) else f.value() for f in fields]
    assert after == before
    # a dialog made now, after the window
    dialog = QDialog(w)
    lay = QVBoxLayout(dialog)
    combo, spin, slider = QComboBox(dialog), QSpinBox(dialog), QSlider(Qt.Orientation.Horizontal)
    combo.addItems(["a", "b", "c"])
    slider.setRange(0, 10)
    for f in (combo, spin, slider):
        lay.addWidget(f)
    lay.addWidget(QPushButton("OK", dialog))
    dialog.show()
    qtbot.waitExposed(dialog)
    for f in (combo, spin, slider):
        assert f.focusPolicy() == Qt.FocusPolicy.StrongFocus
        _wheel(f, _center(f), -1)
    assert (combo.currentIndex(), spin.value(), slider.value()) == (0, 0, 0)
    dialog.close()
    dialog.deleteLater()


def test_wheel_over_the_view_still_zooms(keyed, qtbot) -> None:
    w = keyed
    vp = w.viewport
    cam = vp.plotter.camera
    before = cam.distance if not cam.parallel_projection else cam.parallel_scale
    _wheel(vp, _center(vp), 1)  # away from the user: zoom in
    settle(qtbot, 20)
    after = cam.distance if not cam.parallel_projection else cam.parallel_scale
    assert after < 0.95 * before


# -- 4 and 5. progress dialogs -------------------------------------------------------------------
def _long_job(progress) -> int:
    for i in range(4000):
        progress(i / 4000, "computing the weights of the bones")
        time.sleep(0.002)
    return 1


def _shown_title(dialog: QWidget) -> str:
    """The title as the window manager draws it (Qt adds the application's display name)."""
    name = QGuiApplication.applicationDisplayName()
    title = dialog.windowTitle()
    return f"{title} — {name}" if name and name not in title else title


@pytest.fixture
def progress(window, qtbot):
    """Starts :func:`run_with_progress` on a long job; cancels what is left at the end."""
    workers = []

    def start(title: str, job=_long_job, **kw):
        worker = run_with_progress(window, title, job, min_duration_ms=0, **kw)
        workers.append(worker)
        return worker

    yield start
    for worker in workers:
        if worker.running:
            with qtbot.waitSignal(worker.finished, timeout=5000):
                worker.cancel()


def test_enter_in_a_progress_dialog_does_not_cancel_escape_does(progress, qtbot) -> None:
    results: list[int] = []
    worker = progress("Binding skin", on_success=results.append)
    dialog = worker.dialog
    qtbot.waitUntil(lambda: dialog.isVisible() and dialog.value() > 0, timeout=3000)
    activate(qtbot, dialog)
    (button,) = dialog.findChildren(QPushButton)
    assert not button.isDefault() and not button.autoDefault()
    for key in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
        qtbot.keyClick(_focus() or dialog, key)
        settle(qtbot, 20)
    button.setFocus()
    for key in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
        qtbot.keyClick(button, key)  # on the button itself too
        settle(qtbot, 20)
    assert worker.running and dialog.isVisible() and not dialog.wasCanceled()
    with qtbot.waitSignal(worker.finished, timeout=5000):
        qtbot.keyClick(_focus() or dialog, Qt.Key.Key_Escape)
    assert worker.outcome == "cancelled" and results == []


def test_the_cancel_button_of_a_progress_dialog_cancels(progress, qtbot) -> None:
    worker = progress("Binding skin", on_success=lambda _r: None)
    dialog = worker.dialog
    qtbot.waitUntil(lambda: dialog.isVisible() and dialog.value() > 0, timeout=3000)
    (button,) = dialog.findChildren(QPushButton)
    assert button.text() == "Cancel"
    with qtbot.waitSignal(worker.finished, timeout=5000):
        qtbot.mouseClick(button, Qt.MouseButton.LeftButton)
    assert worker.outcome == "cancelled"


def _quiet_then_talking(progress) -> int:
    """Reports no message for a while (the dialog shows its title alone), then a long one."""
    for i in range(4000):
        progress(i / 4000, "" if i < 300 else "computing the weights of the bones")
        time.sleep(0.002)
    return 1


@pytest.mark.parametrize("title", ["Binding skin", "Simplifying to the new coarse size",
                                   "Opening m2m_human_male.glb"])
def test_progress_dialog_shows_its_title_and_label_whole(progress, qtbot, title) -> None:
    worker = progress(title, _quiet_then_talking, on_success=lambda _r: None)
    dialog = worker.dialog
    bold = QFont(dialog.font())
    bold.setBold(True)
    fm = QFontMetrics(bold)

    def fits() -> None:
        label = next(lb for lb in dialog.findChildren(QLabel) if lb.text() == dialog.labelText())
        assert QFontMetrics(label.font()).horizontalAdvance(label.text()) <= label.width()
        # a title bar also holds the window's icon and its buttons (about 4 title heights)
        title_px = fm.horizontalAdvance(_shown_title(dialog))
        assert title_px + 4 * fm.height() <= dialog.width(), (title_px, dialog.width())

    qtbot.waitUntil(lambda: dialog.isVisible() and dialog.value() > 0, timeout=3000)
    settle(qtbot, 30)
    assert dialog.labelText() == title
    fits()
    qtbot.waitUntil(lambda: "weights" in dialog.labelText(), timeout=3000)
    settle(qtbot, 30)
    fits()
