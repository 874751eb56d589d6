"""The status bar's message shown whole: wrapped over two lines, never resizing the view.

:class:`QStatusBar` draws its temporary message on one line in the room its permanent widgets
leave, and cuts off what does not fit.  :class:`StatusMessage` is a permanent, stretching,
word-wrapped label that follows the bar's message instead (so ``showMessage`` keeps working
everywhere).  The bar is always :data:`LINES` lines high, so that a message coming or going never
resizes the 3D view under the pointer; a message that needs more lines ends its last line with
"…", and the label's tooltip holds the whole text.
"""

from __future__ import annotations

from PySide6.QtCore import QSize, Qt
from PySide6.QtGui import QFontMetrics, QResizeEvent
from PySide6.QtWidgets import QLabel, QSizePolicy, QStatusBar

#: lines of message the bar has room for
LINES = 2
_WRAP = int(Qt.TextFlag.TextWordWrap)


class StatusMessage(QLabel):
    """The status bar's current message, word-wrapped over :data:`LINES` lines.

    Parameters
    ----------
    bar : QStatusBar
        The bar whose ``messageChanged`` it shows; it is added to it as the first permanent
        widget, with all the stretch.

    Attributes
    ----------
    message : str
        The whole current message (the label shows it shortened when it needs more lines).
    """

    def __init__(self, bar: QStatusBar) -> None:
        super().__init__(bar)
        self.setObjectName("StatusMessage")
        self.setWordWrap(True)
        self.setTextFormat(Qt.TextFormat.PlainText)
        self.setAlignment(Qt.AlignmentFlag.AlignLeft | Qt.AlignmentFlag.AlignVCenter)
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        self.setMinimumWidth(1)
        self.message = ""
        bar.insertPermanentWidget(0, self, 1)
        bar.messageChanged.connect(self._show)

    def _show(self, message: str) -> None:
        self.message = message
        self._fit()

    def resizeEvent(self, event: QResizeEvent) -> None:
        super().resizeEvent(event)
        self._fit()

    def _inner_width(self) -> int:
        m = self.contentsMargins()
        return max(1, self.width() - m.left() - m.right())

    def _fits(self, text: str, fm: QFontMetrics) -> bool:
        rect = fm.boundingRect(0, 0, self._inner_width(), 100000, _WRAP, text)
        return rect.height() <= LINES * fm.lineSpacing()

    def _fit(self) -> None:
        """Show the message, cut at a word with "…" when it needs more than :data:`LINES`."""
        fm = QFontMetrics(self.font())
        text = self.message
        if not self._fits(text, fm):
            words = text.split(" ")
            lo, hi = 0, len(words)  # the longest prefix of words that fits with the ellipsis
            while lo < hi:
                mid = (lo + hi + 1) // 2
                if self._fits(" ".join(words[:mid]) + " …", fm):
                    lo = mid
                else:
                    hi = mid - 1
            text = " ".join(words[:lo]) + " …"
        self.setText(text)
        self.setToolTip(self.message if text != self.message else "")

    def sizeHint(self) -> QSize:
        m = self.contentsMargins()
        return QSize(1, LINES * QFontMetrics(self.font()).lineSpacing() + m.top() + m.bottom())

    def minimumSizeHint(self) -> QSize:
        return self.sizeHint()

    # QLabel sizes a wrapped text for a guessed width, and the bar's layout would take the
    # height of its narrowest width: this label is always LINES lines high
    def hasHeightForWidth(self) -> bool:
        return False
