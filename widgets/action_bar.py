"""The action selector: the project's actions (named clips) in a combo box with New, Duplicate,
Rename and Delete buttons, as the header of Blender's Action Editor has them.

A view with intents: :meth:`ActionBar.set_actions` shows the names and the active one (emitting
nothing); a choice in the combo box emits ``switch_requested(name)``, the buttons
``new_requested``, ``duplicate_requested``, ``rename_requested`` and ``delete_requested``.
"""

from __future__ import annotations

from collections.abc import Sequence

from PySide6.QtCore import QSignalBlocker, Signal
from PySide6.QtWidgets import QComboBox, QHBoxLayout, QLabel, QToolButton, QWidget


class ActionBar(QWidget):
    """Combo box of actions and its buttons; see the module docstring.

    Signals
    -------
    switch_requested(str)
    new_requested()
    duplicate_requested()
    rename_requested()
    delete_requested()
    """

    switch_requested = Signal(str)
    new_requested = Signal()
    duplicate_requested = Signal()
    rename_requested = Signal()
    delete_requested = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 2)
        lay.addWidget(QLabel("Action:", self))
        self.combo = QComboBox(self)
        self.combo.setToolTip("The action (clip) the timeline, the editors and playback show")
        self.combo.setMinimumContentsLength(12)
        lay.addWidget(self.combo)
        self.buttons: dict[str, QToolButton] = {}
        for name, tip, signal in (
                ("New", "A new empty action", self.new_requested),
                ("Duplicate", "A copy of this action", self.duplicate_requested),
                ("Rename", "Rename this action…", self.rename_requested),
                ("Delete", "Delete this action (the last one stays)", self.delete_requested)):
            b = QToolButton(self)
            b.setText(name)
            b.setToolTip(tip)
            b.clicked.connect(lambda _c=False, s=signal: s.emit())
            lay.addWidget(b)
            self.buttons[name] = b
        lay.addStretch(1)
        self.combo.activated.connect(
            lambda i: self.switch_requested.emit(self.combo.itemText(i)))

    def set_actions(self, names: Sequence[str], active: str) -> None:
        """Show ``names`` with ``active`` chosen (emits nothing)."""
        with QSignalBlocker(self.combo):
            if [self.combo.itemText(i) for i in range(self.combo.count())] != list(names):
                self.combo.clear()
                self.combo.addItems(list(names))
            self.combo.setCurrentIndex(list(names).index(active) if active in names else -1)
        self.buttons["Delete"].setEnabled(len(names) > 1)
