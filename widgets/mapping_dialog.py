"""The BVH joint mapping dialog: which motion joint drives each joint of the character.

A view: it shows a proposed mapping (from :func:`geometry.retarget.auto_correspondence`) as one
row per character joint with a combo box of the motion's joints, and hands back the edited
mapping and the import options.  It computes nothing.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDialog,
    QDialogButtonBox,
    QFormLayout,
    QHeaderView,
    QLabel,
    QSpinBox,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

logger = logging.getLogger(__name__)

NONE_LABEL = "(none: follows its parent)"

#: retargeting modes shown to the user (geometry.retarget.MODES)
MODE_LABELS = {
    "rest": "Rest: turn each bone as the motion's bone turns from its rest pose",
    "direction": "Direction: point each bone where the motion's bone points",
}


class MappingDialog(QDialog):
    """Edit a ``{character joint: motion joint or None}`` mapping and the key spacing.

    Parameters
    ----------
    targets : sequence of str
        The character's joints, one row each.
    sources : sequence of str
        The motion's joints (the choices).
    mapping : mapping of str to str or None
        The proposed mapping.
    motion_frames : int
        Number of motion samples (shown).
    motion_fps : float
        The motion's sample rate (shown).
    """

    def __init__(
        self,
        targets: Sequence[str],
        sources: Sequence[str],
        mapping: Mapping[str, str | None],
        *,
        motion_frames: int,
        motion_fps: float,
        parent: QWidget | None = None,
    ) -> None:
        super().__init__(parent)
        self.setWindowTitle("Import BVH Motion: joint mapping")
        self.targets = tuple(targets)
        self.sources = tuple(sources)
        n_mapped = sum(mapping.get(t) is not None for t in self.targets)
        info = QLabel(
            f"{motion_frames} motion frames at {motion_fps:g} fps. {n_mapped} of "
            f"{len(self.targets)} character joints matched automatically (by topology and limb "
            "direction); change any row. Unmapped joints keep their rest rotation relative to "
            "their parent.", self)
        info.setWordWrap(True)
        self.table = QTableWidget(len(self.targets), 2, self)
        self.table.setHorizontalHeaderLabels(["Character joint", "Motion joint"])
        self.table.horizontalHeader().setSectionResizeMode(0, QHeaderView.ResizeMode.Stretch)
        self.table.horizontalHeader().setSectionResizeMode(1, QHeaderView.ResizeMode.Stretch)
        self.table.verticalHeader().setVisible(False)
        self.combos: dict[str, QComboBox] = {}
        for row, name in enumerate(self.targets):
            item = QTableWidgetItem(name)
            self.table.setItem(row, 0, item)
            combo = QComboBox(self.table)
            combo.addItem(NONE_LABEL, None)
            for s in self.sources:
                combo.addItem(s, s)
            self.combos[name] = combo
            self.table.setCellWidget(row, 1, combo)
            self.set_source(name, mapping.get(name))

        self.mode_combo = QComboBox(self)
        for mode, label in MODE_LABELS.items():
            self.mode_combo.addItem(label, mode)
        self.step_spin = QSpinBox(self)
        self.step_spin.setRange(1, 1000)
        self.step_spin.setValue(4)
        self.step_spin.setSuffix(" frames")
        self.step_spin.setToolTip("A key-pose every this many timeline frames")
        self.start_spin = QSpinBox(self)
        self.start_spin.setRange(-100_000, 100_000)
        self.start_spin.setValue(1)
        self.start_spin.setToolTip("The timeline frame of the motion's first frame")
        self.anchor_check = QCheckBox("Start where the character stands (feet on its ground)",
                                      self)
        self.anchor_check.setChecked(True)
        self.anchor_check.setToolTip(
            "Shift the whole motion so that its first key stands at the character's place: the "
            "motion's own start position and hip height are replaced, its travel is kept")
        form = QFormLayout()
        form.addRow("Retarget", self.mode_combo)
        form.addRow("Key every", self.step_spin)
        form.addRow("Start at frame", self.start_spin)
        form.addRow("Root motion", self.anchor_check)

        self.buttons = QDialogButtonBox(
            QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel, self)
        self.buttons.button(QDialogButtonBox.StandardButton.Ok).setText("Import")
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        lay = QVBoxLayout(self)
        lay.addWidget(info)
        lay.addWidget(self.table, 1)
        lay.addLayout(form)
        lay.addWidget(self.buttons)
        self.resize(520, 560)

    def set_source(self, target: str, source: str | None) -> None:
        """Map ``target`` to the motion joint ``source`` (None: unmapped)."""
        combo = self.combos[target]
        i = combo.findData(source) if source is not None else 0
        if i < 0:
            raise KeyError(f"the motion has no joint {source!r}")
        combo.setCurrentIndex(i)

    def mapping(self) -> dict[str, str | None]:
        """The edited ``{character joint: motion joint or None}``."""
        return {t: self.combos[t].currentData() for t in self.targets}

    @property
    def mode(self) -> str:
        return str(self.mode_combo.currentData())

    def set_mode(self, mode: str) -> None:
        self.mode_combo.setCurrentIndex(max(0, self.mode_combo.findData(mode)))

    @property
    def step(self) -> int:
        return self.step_spin.value()

    @property
    def start(self) -> int:
        return self.start_spin.value()

    @property
    def anchored(self) -> bool:
        return self.anchor_check.isChecked()
