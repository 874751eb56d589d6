"""The Pose dock: the IK drag's chain length and the pose library (save, apply with a blend,
delete).

Like the Rig dock (widgets/rig_panel.py) it only emits intents and shows what it is told
(:meth:`PosePanel.set_poses`); the controller keeps the library in the document.
"""

from __future__ import annotations

from collections.abc import Sequence

from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtWidgets import (
    QDockWidget,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QListWidget,
    QPushButton,
    QSlider,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

#: the longest IK chain the spin box offers (bones)
MAX_CHAIN = 32


class PosePanel(QDockWidget):
    """IK chain length and the pose library.

    Signals
    -------
    chain_changed(int)
        Bones of the IK chain (0: automatic).
    save_requested()
        *Save Pose…*: the controller asks for a name.
    apply_requested(str, float)
        Apply the named pose with a blend in ``[0, 1]`` (*Apply*, or a double click).
    delete_requested(str)
    """

    chain_changed = Signal(int)
    save_requested = Signal()
    apply_requested = Signal(str, float)
    delete_requested = Signal(str)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__("Pose", parent)
        self.setObjectName("PoseDock")
        body = QWidget(self)
        layout = QVBoxLayout(body)
        form = QFormLayout()
        self.chain = QSpinBox(body)
        self.chain.setRange(0, MAX_CHAIN)
        self.chain.setSpecialValueText("Auto")
        self.chain.setSuffix(" bones")
        self.chain.setToolTip(
            "How many bones above the dragged joint follow an IK drag. Auto: the last two "
            "of an arm or a leg (shoulder and hip stay), the whole limb otherwise")
        self.chain.valueChanged.connect(self.chain_changed.emit)
        form.addRow("IK chain", self.chain)
        layout.addLayout(form)
        layout.addWidget(QLabel("Pose library", body))
        self.poses = QListWidget(body)
        self.poses.itemDoubleClicked.connect(lambda _item: self._apply())
        self.poses.currentRowChanged.connect(lambda _row: self._enable())
        layout.addWidget(self.poses)
        row = QHBoxLayout()
        row.addWidget(QLabel("Blend", body))
        self.blend = QSlider(Qt.Orientation.Horizontal, body)
        self.blend.setRange(0, 100)
        self.blend.setValue(100)
        self.blend_label = QLabel("100 %", body)
        self.blend.valueChanged.connect(lambda v: self.blend_label.setText(f"{v} %"))
        row.addWidget(self.blend, 1)
        row.addWidget(self.blend_label)
        layout.addLayout(row)
        buttons = QHBoxLayout()
        self.save_button = QPushButton("Save Pose…", body)
        self.apply_button = QPushButton("Apply", body)
        self.delete_button = QPushButton("Delete", body)
        self.save_button.clicked.connect(self.save_requested.emit)
        self.apply_button.clicked.connect(self._apply)
        self.delete_button.clicked.connect(self._delete)
        for b in (self.save_button, self.apply_button, self.delete_button):
            buttons.addWidget(b)
        layout.addLayout(buttons)
        layout.addStretch(1)
        self.setWidget(body)
        self._enable()

    @property
    def chosen(self) -> str | None:
        item = self.poses.currentItem()
        return None if item is None else item.text()

    def set_poses(self, names: Sequence[str]) -> None:
        """The library's pose names, in order (the chosen one stays chosen if it is there)."""
        keep = self.chosen
        with QSignalBlocker(self.poses):
            self.poses.clear()
            self.poses.addItems(list(names))
            if keep in names:
                self.poses.setCurrentRow(list(names).index(keep))
            elif names:
                self.poses.setCurrentRow(len(names) - 1)
        self._enable()

    def set_chain(self, bones: int) -> None:
        with QSignalBlocker(self.chain):
            self.chain.setValue(int(bones))

    def _enable(self) -> None:
        on = self.chosen is not None
        self.apply_button.setEnabled(on)
        self.delete_button.setEnabled(on)

    def _apply(self) -> None:
        if self.chosen is not None:
            self.apply_requested.emit(self.chosen, self.blend.value() / 100.0)

    def _delete(self) -> None:
        if self.chosen is not None:
            self.delete_requested.emit(self.chosen)
