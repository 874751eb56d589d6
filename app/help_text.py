"""What Help says: the keyboard reference made from the window's actions, and the mouse.

The keys are read from the actions at the moment Help opens (menus, sub-menus, and actions that
live only on the window or the 3D view), so the reference lists what the window really binds.
The mouse is bundled text (resources/help/mouse.md).
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence
from PySide6.QtWidgets import QMainWindow, QMenu

import resources


def _keys(action: QAction) -> str:
    return ", ".join(s.toString(QKeySequence.SequenceFormat.NativeText)
                     for s in action.shortcuts() if not s.isEmpty())


def _cell(text: str) -> str:
    return text.replace("&&", "\0").replace("&", "").replace("\0", "&").replace("|", "\\|")


def _menu_rows(menu: QMenu, path: str, seen: set[int], rows: list[tuple[str, str, str]]) -> None:
    for action in menu.actions():
        sub = action.menu()
        if sub is not None:
            _menu_rows(sub, f"{path} > {_cell(sub.title())}", seen, rows)
            continue
        seen.add(id(action))
        keys = _keys(action)
        if keys and not action.isSeparator():
            where = " (3D view)" if (
                action.shortcutContext() == Qt.ShortcutContext.WidgetWithChildrenShortcut) else ""
            rows.append((keys + where, _cell(action.text()), path))


def shortcut_reference(window: QMainWindow) -> str:
    """Markdown: every shortcut of the window's actions, by menu, then the mouse."""
    rows: list[tuple[str, str, str]] = []
    seen: set[int] = set()
    for top in window.menuBar().actions():
        if top.menu() is not None:
            _menu_rows(top.menu(), _cell(top.menu().title()), seen, rows)
    for action in window.findChildren(QAction):
        keys = _keys(action)
        if keys and id(action) not in seen:
            seen.add(id(action))
            rows.append((keys, _cell(action.text() or action.toolTip()), "(no menu)"))
    lines = ["## Keyboard", "", "| keys | command | menu |", "|---|---|---|"]
    lines += [f"| {k} | {t} | {m} |" for k, t, m in rows]
    return "\n".join(lines) + "\n\n" + resources.mouse_markdown()
