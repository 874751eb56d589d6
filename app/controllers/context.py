"""What a controller is given: the document and its neighbours, never the main window.

Controllers are independent of each other (an import-linter contract in pyproject.toml): each
takes a :class:`ControllerContext` and the widgets it drives, turns their intents into geometry
calls and undo commands, and tells the window what it has to say through the context's
:class:`Reporter`.  The window (:class:`app.main_window.MainWindow`, the composition root) makes
the context, the widgets and the controllers, and wires one controller's intents to another's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast

from PySide6.QtCore import QObject, QSettings, Qt
from PySide6.QtGui import QAction, QKeySequence, QUndoCommand, QUndoStack
from PySide6.QtWidgets import QDockWidget, QStatusBar, QWidget

from app.document.document import Document
from app.skin_model import SkinModel
from geometry.errors import DualPoseError
from widgets.viewport import Viewport

#: a press and release closer than this (pixels) is a click
CLICK_TOLERANCE = 4.0


class Reporter(Protocol):
    """Where a controller says what happened: the status bar and error dialogs."""

    def status(self, message: str, ms: int = 6000) -> None: ...

    def show_error(self, title: str, message: str) -> None: ...


class Host(Protocol):
    """The window's parts a controller adds to: docks, actions, the status bar, the close of
    the window (an event filter); it is the parent of the controller's dialogs and actions.
    Menus are the window's to compose: a controller offers its actions and menus."""

    def addDockWidget(self, area: Qt.DockWidgetArea, dock: QDockWidget) -> None: ...

    def tabifyDockWidget(self, first: QDockWidget, second: QDockWidget) -> None: ...

    def addAction(self, action: QAction) -> None: ...

    def statusBar(self) -> QStatusBar: ...

    def installEventFilter(self, obj: QObject) -> None: ...


@dataclass(frozen=True)
class ControllerContext:
    """The document, its undo stack, the skin model, the settings, the reporter, the host (a
    window: :class:`Host`), and the 3D view the controllers draw in."""

    document: Document
    undo_stack: QUndoStack
    skin: SkinModel
    settings: QSettings
    reporter: Reporter
    host: Host
    viewport: Viewport

    @property
    def parent(self) -> QWidget:
        """The parent of a controller's dialogs, actions and workers (the host window)."""
        return cast(QWidget, self.host)

    def status(self, message: str, ms: int = 6000) -> None:
        self.reporter.status(message, ms)

    def show_error(self, title: str, message: str) -> None:
        self.reporter.show_error(title, message)

    def push(self, make: Callable[[], QUndoCommand]) -> bool:
        """Make an edit's command and push it; a refused edit (the command raises a
        :class:`geometry.errors.DualPoseError`) says why in the status bar instead."""
        try:
            cmd = make()
        except DualPoseError as exc:
            self.status(str(exc), 8000)
            return False
        self.undo_stack.push(cmd)
        return True


class Controller(QObject):
    """The base of the window's controllers: the context and the parts of it every controller
    uses, as attributes (``document``, ``undo_stack``, ``viewport``, ``skin``)."""

    def __init__(self, ctx: ControllerContext) -> None:
        super().__init__(ctx.parent)
        self.ctx = ctx
        self.document = ctx.document
        self.undo_stack = ctx.undo_stack
        self.viewport = ctx.viewport
        self.skin = ctx.skin


def view_action(
    ctx: ControllerContext, text: str, slot: Callable[..., Any], shortcut: str | None = None,
    *, checkable: bool = False, checked: bool = False, view_shortcut: bool = True,
) -> QAction:
    """An action of the window; with ``view_shortcut`` its key acts only while the 3D view has
    the focus (the keys mean something else in the docks' lists and spin boxes)."""
    act = QAction(text, ctx.parent, checkable=checkable)
    if checkable:
        act.setChecked(checked)
        act.toggled.connect(slot)
    else:
        act.triggered.connect(lambda _checked=False: slot())
    if shortcut:
        act.setShortcut(QKeySequence(shortcut))
        if view_shortcut:
            act.setShortcutContext(Qt.ShortcutContext.WidgetWithChildrenShortcut)
            ctx.viewport.addAction(act)
    return act


def window_action(ctx: ControllerContext, text: str, slot: Callable[[], object],
                  shortcut: str | None = None, tip: str = "") -> QAction:
    """An action of the window that calls ``slot()`` (a File-menu entry: the window composes
    the menu); its shortcut works anywhere in the window."""
    act = QAction(text, ctx.parent)
    act.triggered.connect(lambda _checked=False: slot())
    if shortcut:
        act.setShortcut(QKeySequence(shortcut))
        ctx.host.addAction(act)
    act.setToolTip(tip or text)
    act.setStatusTip(tip or text)
    return act


def is_click(press: Any, release: Any) -> bool:
    """A press and release (``QPointF``) within :data:`CLICK_TOLERANCE` pixels of each other."""
    return press is not None and (release - press).manhattanLength() <= CLICK_TOLERANCE
