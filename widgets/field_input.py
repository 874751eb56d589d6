"""How the application's value fields (combo boxes, spin boxes, sliders) take the wheel and keys.

Desktop habits, for every such field of every window, dock and dialog, made now or later:

- **The wheel changes a field only while it has the focus.**  A wheel over a dock scrolls the
  dock, even when the pointer passes over a combo box (it used to switch the binding method).
  The fields' focus policy becomes ``StrongFocus`` (Qt's default for combo and spin boxes,
  ``WheelFocus``, lets a wheel take the focus first), and a wheel that reaches a field without
  the focus goes to the scroll area around it.
- **A spin box takes the letters only while it is typed in.**  With the focus but no typing (an
  arrow clicked, a value committed) the single-key shortcuts (I, Space, K, ...) act, since a
  number has no letters; digits, signs, the arrows and Ctrl keys stay the field's.  A line edit
  keeps every key.

One application-level event filter rather than a mixin on every field class: Qt's own dialogs
and any field a later module creates follow the same rules without subclassing.
"""

from __future__ import annotations

import logging

from PySide6.QtCore import QCoreApplication, QEvent, QObject, Qt
from PySide6.QtGui import QKeyEvent, QWheelEvent
from PySide6.QtWidgets import (
    QAbstractScrollArea,
    QAbstractSlider,
    QAbstractSpinBox,
    QApplication,
    QComboBox,
    QScrollBar,
    QWidget,
)

logger = logging.getLogger(__name__)

#: fields whose value the wheel changes (a scroll bar scrolls: it keeps the wheel)
_FIELDS = (QComboBox, QAbstractSpinBox, QAbstractSlider)
_COMMAND_MODIFIERS = Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.MetaModifier


def is_wheel_field(obj: QObject) -> bool:
    """A combo box, spin box or slider (not a scroll bar)."""
    return isinstance(obj, _FIELDS) and not isinstance(obj, QScrollBar)


def _field_of(obj: QObject) -> QWidget | None:
    """The field that ``obj`` is, or whose part it is (a spin box's line edit)."""
    for candidate in (obj, obj.parent()):
        if candidate is not None and is_wheel_field(candidate):
            return candidate  # type: ignore[return-value]
    return None


def _spin_box_of(obj: QObject) -> QAbstractSpinBox | None:
    if isinstance(obj, QAbstractSpinBox):
        return obj
    parent = obj.parent()
    return parent if isinstance(parent, QAbstractSpinBox) else None


def being_typed_in(spin: QAbstractSpinBox) -> bool:
    """The user typed into the spin box since its value was last committed (Enter, focus out)."""
    edit = spin.lineEdit()
    return edit is not None and edit.isModified()


class FieldInputFilter(QObject):
    """The application-level event filter; :func:`install` puts one on the application."""

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        kind = event.type()
        if kind == QEvent.Type.Polish and is_wheel_field(obj):
            prepare_field(obj)  # type: ignore[arg-type]
        elif kind == QEvent.Type.Wheel:
            field = _field_of(obj)
            if field is not None and not field.hasFocus():
                assert isinstance(event, QWheelEvent)
                _scroll_instead(field, event)
                return True
        elif kind == QEvent.Type.ShortcutOverride:
            spin = _spin_box_of(obj)
            if spin is not None and isinstance(event, QKeyEvent) and _lets_through(spin, event):
                return True  # not accepted by the field: the shortcut runs
        return False


def _scroll_instead(field: QWidget, event: QWheelEvent) -> None:
    """Give a wheel to the scroll area around ``field`` (none: the wheel does nothing).

    Sent on explicitly and accepted, so that it scrolls once: Qt passes an ignored wheel on to
    the parents only when it came from the window system, not when a program sent it.
    """
    event.accept()
    area = field.parentWidget()
    while area is not None and not isinstance(area, QAbstractScrollArea):
        area = area.parentWidget()
    if area is None:
        return
    target = area.viewport()
    pos = target.mapFromGlobal(event.globalPosition())
    QApplication.sendEvent(target, QWheelEvent(
        pos, event.globalPosition(), event.pixelDelta(), event.angleDelta(), event.buttons(),
        event.modifiers(), event.phase(), event.inverted(), event.source()))


def _lets_through(spin: QAbstractSpinBox, event: QKeyEvent) -> bool:
    text = event.text()
    if event.modifiers() & _COMMAND_MODIFIERS or not text:
        return False
    return (text.isalpha() or text == " ") and not being_typed_in(spin)


def prepare_field(field: QWidget) -> None:
    """StrongFocus for a field that would take the focus from a wheel; a spin box's typing ends
    with each commit (so that the letters are shortcuts again)."""
    if field.focusPolicy() == Qt.FocusPolicy.WheelFocus:
        field.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
    if isinstance(field, QAbstractSpinBox) and not field.property("_dualpose_field"):
        field.setProperty("_dualpose_field", True)
        edit = field.lineEdit()
        field.editingFinished.connect(lambda: edit.setModified(False))


def install(app: QCoreApplication | None = None) -> FieldInputFilter:
    """Put the filter on the application (once) and prepare the fields that already exist."""
    app = app or QApplication.instance()
    if app is None:
        raise RuntimeError("install() needs a QApplication")
    installed = app.findChild(FieldInputFilter)
    if installed is None:
        installed = FieldInputFilter(app)
        app.installEventFilter(installed)
        logger.debug("field input filter installed")
    for w in QApplication.allWidgets():
        if is_wheel_field(w):
            prepare_field(w)
    return installed
