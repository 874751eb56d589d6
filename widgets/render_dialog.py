"""The choices of one render (File > Render Animation / Render Video): output, camera, image
size, overlays and frame range.

A view: it collects the choices and hands them over as :class:`RenderOptions` when the user
presses *Render*; it renders nothing and creates no folder (the caller does, so that a folder
typed here that does not exist yet is made, not refused).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDialog,
    QDialogButtonBox,
    QFileDialog,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

logger = logging.getLogger(__name__)

#: the image sizes offered besides the viewport's own
PRESET_SIZES: tuple[tuple[str, tuple[int, int]], ...] = (
    ("1280 × 720 (HD)", (1280, 720)),
    ("1920 × 1080 (Full HD)", (1920, 1080)),
    ("960 × 720", (960, 720)),
)
#: what the overlays check box draws into the frames
OVERLAYS = "skeleton, onion skin, trail, grid, coarse wireframe, stroke traces"
MAX_SIDE = 8192


@dataclass(frozen=True)
class RenderOptions:
    """One render's choices.

    ``framed`` is the camera (True: the whole character framed from the default angle; False:
    the current view); ``size`` is ``(w, h)`` pixels; ``overlays`` draws the viewport's helpers.
    """

    output: Path
    framed: bool
    size: tuple[int, int]
    overlays: bool
    start: int
    end: int


class RenderDialog(QDialog):
    """Output file or folder, camera, image size, overlays and frame range of a render.

    Parameters
    ----------
    video : bool
        One video file (the output is a file name) or PNG frames (a folder).
    output : Path
        The proposed output.
    view_size : (w, h)
        The viewport's size: the default image size.
    start, end : int
        The proposed frame range (the timeline's).
    video_filter : str
        The file chooser's filter for video names.
    """

    def __init__(self, *, video: bool, output: Path, view_size: tuple[int, int], start: int,
                 end: int, video_filter: str = "", parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.video = video
        self.video_filter = video_filter
        self.setWindowTitle("Render Video" if video else "Render Animation")
        form = QFormLayout()

        self.output_edit = QLineEdit(str(output))
        self.output_edit.setToolTip("The video file" if video else
                                    "The folder of frame_NNNN.png files (created if missing)")
        self.browse_button = QPushButton("Browse…")
        self.browse_button.clicked.connect(self.browse)
        row = QHBoxLayout()
        row.addWidget(self.output_edit, 1)
        row.addWidget(self.browse_button)
        form.addRow("Video file:" if video else "Folder:", row)

        self.camera = QComboBox()
        self.camera.addItem("Current view", False)
        self.camera.addItem("Framed character", True)
        self.camera.setToolTip("The viewport's camera as it is now, or the whole character "
                               "framed from the default angle")
        form.addRow("Camera:", self.camera)

        self.size_choice = QComboBox()
        w, h = view_size
        self.size_choice.addItem(f"Viewport ({w} × {h})", (w, h))
        for text, size in PRESET_SIZES:
            self.size_choice.addItem(text, size)
        self.size_choice.addItem("Custom", None)
        self.width_spin, self.height_spin = QSpinBox(), QSpinBox()
        for spin, value in ((self.width_spin, w), (self.height_spin, h)):
            spin.setRange(16, MAX_SIDE)
            spin.setValue(value)
            spin.setSuffix(" px")
        sizes = QHBoxLayout()
        sizes.addWidget(self.size_choice, 1)
        sizes.addWidget(self.width_spin)
        sizes.addWidget(QLabel("×"))
        sizes.addWidget(self.height_spin)
        form.addRow("Image size:", sizes)
        self.size_choice.currentIndexChanged.connect(self._on_size_choice)
        self._on_size_choice()

        self.overlays = QCheckBox(f"Draw the overlays ({OVERLAYS})")
        self.overlays.setToolTip("Off: a clean render of the character, the same picture as "
                                 "`dualpose render`. On: the viewport as it looks, helpers "
                                 "included")
        form.addRow("", self.overlays)

        self.start_spin, self.end_spin = QSpinBox(), QSpinBox()
        for spin, value in ((self.start_spin, start), (self.end_spin, end)):
            spin.setRange(-100000, 100000)
            spin.setValue(value)
        frames = QHBoxLayout()
        frames.addWidget(self.start_spin)
        frames.addWidget(QLabel("to"))
        frames.addWidget(self.end_spin)
        frames.addStretch(1)
        form.addRow("Frames:", frames)

        self.message = QLabel("")
        self.message.setStyleSheet("color: #d04040")
        self.message.setWordWrap(True)
        self.buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok
                                        | QDialogButtonBox.StandardButton.Cancel)
        self.render_button = self.buttons.button(QDialogButtonBox.StandardButton.Ok)
        self.render_button.setText("Render")
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addWidget(self.message)
        layout.addWidget(self.buttons)

    def _on_size_choice(self) -> None:
        size = self.size_choice.currentData()
        custom = size is None
        self.width_spin.setEnabled(custom)
        self.height_spin.setEnabled(custom)
        if not custom:
            self.width_spin.setValue(size[0])
            self.height_spin.setValue(size[1])

    def browse(self) -> None:
        current = self.output_edit.text().strip()
        if self.video:
            path, _ = QFileDialog.getSaveFileName(self, "Render animation as video", current,
                                                  self.video_filter)
        else:
            path = QFileDialog.getExistingDirectory(self, "Render animation into folder",
                                                    current)
        if path:
            self.output_edit.setText(path)

    def options(self) -> RenderOptions:
        """The choices as they stand."""
        return RenderOptions(
            output=Path(self.output_edit.text().strip()).expanduser(),
            framed=bool(self.camera.currentData()),
            size=(self.width_spin.value(), self.height_spin.value()),
            overlays=self.overlays.isChecked(),
            start=self.start_spin.value(),
            end=self.end_spin.value(),
        )

    def accept(self) -> None:
        if not self.output_edit.text().strip():
            self.message.setText("Choose where the render goes.")
            return
        if self.end_spin.value() < self.start_spin.value():
            self.message.setText("The last frame comes before the first.")
            return
        super().accept()
