"""A progress dialog that cancels only when asked to and shows its title and label whole.

:class:`QProgressDialog` as the application's long jobs use it (app/controllers/worker.py and
the frame renderer in app/controllers/interchange_controller.py), with two desktop habits:

- Cancel by its button or Esc only.  Qt's cancel button is a dialog's auto-default button, so
  Enter (pressed to confirm whatever came before, or out of habit) cancelled the work; here the
  button is never the default one and Enter / Return do nothing.
- The window is wide enough for its title as the window manager draws it (with the
  application's name after it, the icon and the title bar's buttons) and for its label, measured
  with the font's metrics: a narrow dialog showed "Bindin… lPose".
"""

from __future__ import annotations

import logging

from PySide6.QtCore import QEvent, Qt
from PySide6.QtGui import QFont, QFontMetrics, QGuiApplication, QKeyEvent
from PySide6.QtWidgets import QProgressDialog, QPushButton, QWidget

logger = logging.getLogger(__name__)

#: room for the window manager's icon and buttons on the title bar, in title-font line heights
TITLE_BAR_EXTRA_LINES = 8
#: Qt's separator between a window's title and the application's name (the xcb platform's)
TITLE_SEPARATOR = " \u2014 "


def shown_title(title: str) -> str:
    """The title as a window manager shows it: Qt appends the application's display name."""
    name = QGuiApplication.applicationDisplayName()
    if not title:
        return name
    return title if not name or title.endswith(name) else f"{title}{TITLE_SEPARATOR}{name}"


class ProgressDialog(QProgressDialog):
    """A window-modal progress dialog with a Cancel button that Enter does not press.

    Parameters
    ----------
    title : str
        Window title, and the label until :meth:`setLabelText` says more.
    maximum : int
        Steps of the bar (0: a busy bar).
    parent : QWidget, optional
    min_duration_ms : int
        The dialog appears only when the work takes longer.
    """

    def __init__(self, title: str, maximum: int, parent: QWidget | None = None, *,
                 min_duration_ms: int = 300) -> None:
        super().__init__(title, "Cancel", 0, maximum, parent)
        # Qt's own button (replacing it would leave two Esc shortcuts, so Esc would do nothing)
        self.cancel_button: QPushButton = self.findChild(QPushButton)
        self.cancel_button.setAutoDefault(False)
        self.cancel_button.setDefault(False)
        self.setWindowTitle(title)
        self.setWindowModality(Qt.WindowModality.WindowModal)
        self.setMinimumDuration(min_duration_ms)
        self.setAutoClose(False)
        self.setAutoReset(False)
        self._fit()

    def title_width(self) -> int:
        """Pixels the title bar needs: the shown title in bold, the icon and the buttons."""
        bold = QFont(self.font())
        bold.setBold(True)
        fm = QFontMetrics(bold)
        return fm.horizontalAdvance(shown_title(self.windowTitle())) \
            + TITLE_BAR_EXTRA_LINES * fm.height()

    def setLabelText(self, text: str) -> None:
        super().setLabelText(text)
        self._fit()

    def _fit(self) -> None:
        """At least as wide as the title bar and the label need (Qt's own size follows the
        label's size hint, never the title)."""
        need = max(self.title_width(), self.sizeHint().width())
        if self.minimumWidth() < need:
            self.setMinimumWidth(need)
        if self.width() < need:
            self.resize(need, self.height())

    def changeEvent(self, event: QEvent) -> None:
        super().changeEvent(event)
        if event.type() in (QEvent.Type.WindowTitleChange, QEvent.Type.FontChange):
            self._fit()

    def keyPressEvent(self, event: QKeyEvent) -> None:
        if event.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
            event.accept()  # confirms nothing here, and never cancels
            return
        super().keyPressEvent(event)
