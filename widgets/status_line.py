"""The status bar's message shown whole: wrapped over as many lines as it needs.

:class:`QStatusBar` draws its temporary message on one line in the room its permanent widgets
leave, and cuts off what does not fit.  :class:`StatusMessage` is a permanent, stretching,
word-wrapped label that follows the bar's message instead (so ``showMessage`` keeps working
everywhere).  The bar keeps room for :data:`MIN_LINES` lines, so that the usual message does
not resize the 3D view above it each time it comes and goes; a longer one grows the bar.
"""

from __future__ import annotations

from PySide6.QtCore import QSize, Qt
from PySide6.QtGui import QFontMetrics, QResizeEvent
from PySide6.QtWidgets import QLabel, QSizePolicy, QStatusBar

#: lines of message the bar always has room for
MIN_LINES = 2


class StatusMessage(QLabel):
    """The status bar's current message, word-wrapped over as many lines as it needs.

    Parameters
    ----------
    bar : QStatusBar
        The bar whose ``messageChanged`` it shows; it is added to it as the first permanent
        widget, with all the stretch.
    """

    def __init__(self, bar: QStatusBar) -> None:
        super().__init__(bar)
        self.setObjectName("StatusMessage")
        self.setWordWrap(True)
        self.setTextFormat(Qt.TextFormat.PlainText)
        self.setAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter)
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.setMinimumWidth(1)
        self._height = self.heightForWidth(0)
        bar.insertPermanentWidget(0, self, 1)
        bar.messageChanged.connect(self._show)

    def _show(self, message: str) -> None:
        self.setText(message)
        self._fit()

    def resizeEvent(self, event: QResizeEvent) -> None:
        super().resizeEvent(event)
        self._fit()

    def heightForWidth(self, width: int) -> int:
        """The wrapped text's height in ``width`` pixels (at least :data:`MIN_LINES` lines)."""
        m = self.contentsMargins()
        inner = max(1, width - m.left() - m.right())
        fm = QFontMetrics(self.font())
        rect = fm.boundingRect(0, 0, inner, 100000, int(Qt.TextFlag.TextWordWrap), self.text())
        least = MIN_LINES * fm.lineSpacing()
        return max(least, rect.height()) + m.top() + m.bottom()

    def _fit(self) -> None:
        height = self.heightForWidth(self.width())
        if height != self._height:
            self._height = height
            self.updateGeometry()

    # QLabel sizes a wrapped text for a guessed width, and the bar's layout would take the
    # height of its narrowest width: this label is as tall as its text in the width it has
    def hasHeightForWidth(self) -> bool:
        return False

    def sizeHint(self) -> QSize:
        return QSize(1, self._height)

    def minimumSizeHint(self) -> QSize:
        return QSize(1, self._height)
