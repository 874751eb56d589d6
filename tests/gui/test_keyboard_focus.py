"""Keyboard, mouse wheel and focus as on a desktop: no shortcut bound twice in one scope."""

from __future__ import annotations

from collections.abc import Iterator

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import (
    QDockWidget,
    QMenu,
    QMenuBar,
    QToolBar,
    QToolButton,
    QWidget,
)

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
    w.rig_controller.panel.show()  # the rig stage's dock, as Rig > Bind Skin shows it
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
    assert not _overlap(w.rig_controller.act_xray, w.animation_controller.act_delete_tl)


def test_extract_skeleton_and_corrective_export_have_their_own_keys(trex, qtbot) -> None:
    w = trex
    activate(qtbot, w)
    w.viewport.setFocus()
    settle(qtbot)
    qtbot.keyClick(w.viewport, Qt.Key.Key_I)  # a key: the corrective export needs one
    assert w.project_controller.act_export_corrected.isEnabled()
    extract = w.rig_controller.act_extract.shortcut()
    corrective = w.project_controller.act_export_corrected.shortcut()
    assert not extract.isEmpty() and not corrective.isEmpty() and extract != corrective
    seen: list[str] = []
    for act, name in ((w.rig_controller.act_extract, "extract"),
                      (w.project_controller.act_export_corrected, "corrective")):
        act.triggered.disconnect()  # record the trigger instead of extracting / a file dialog
        act.triggered.connect(lambda _checked=False, name=name: seen.append(name))
    for seq in (extract, corrective):
        combo = seq[0]
        qtbot.keyClick(w.viewport, combo.key(), combo.keyboardModifiers())
        settle(qtbot, 5)
    assert seen == ["extract", "corrective"]
