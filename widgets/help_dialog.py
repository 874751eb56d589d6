"""Help: the keyboard and mouse reference and the walk-through, from text given to it (offline).

The dialog only shows Markdown (:meth:`QTextBrowser.setMarkdown`); what it says is made by the
application (the shortcuts from its actions, the walk-through bundled in resources/).
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import (
    QDialog,
    QDialogButtonBox,
    QTabWidget,
    QTextBrowser,
    QVBoxLayout,
    QWidget,
)

#: tab indices
KEYS_TAB = 0
WALKTHROUGH_TAB = 1


class HelpDialog(QDialog):
    """A non-modal dialog with two tabs of Markdown: keys and mouse, and the walk-through.

    Parameters
    ----------
    keys_markdown, walkthrough_markdown : str
    parent : QWidget, optional
    """

    def __init__(self, keys_markdown: str, walkthrough_markdown: str,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setObjectName("HelpDialog")
        self.setWindowTitle("Help")
        self.setWindowFlag(Qt.WindowType.WindowContextHelpButtonHint, False)
        self.tabs = QTabWidget(self)
        self.keys_view = self._browser(keys_markdown)
        self.walkthrough_view = self._browser(walkthrough_markdown)
        self.tabs.addTab(self.keys_view, "Keyboard and Mouse")
        self.tabs.addTab(self.walkthrough_view, "Walk-through")
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Close, self)
        buttons.rejected.connect(self.close)
        lay = QVBoxLayout(self)
        lay.addWidget(self.tabs)
        lay.addWidget(buttons)
        self.resize(720, 640)

    def _browser(self, markdown: str) -> QTextBrowser:
        view = QTextBrowser(self)
        view.setOpenExternalLinks(False)
        view.setMarkdown(markdown)
        return view

    def set_keys(self, markdown: str) -> None:
        """Show a new keys and mouse reference (the window's actions changed)."""
        self.keys_view.setMarkdown(markdown)

    def show_tab(self, index: int) -> None:
        """Show the dialog (raised) on tab ``index``."""
        self.tabs.setCurrentIndex(index)
        self.show()
        self.raise_()
        self.activateWindow()
