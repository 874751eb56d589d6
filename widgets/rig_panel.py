"""The Rig dock: skeleton and binding buttons, binding options, bone list, weight and pose view.

Views subscribe, never mutate: the panel only emits intents (``extract_requested``,
``bone_selected(j)``, ``rotation_edited(j, x, y, z)`` ...) and shows what it is told
(:meth:`RigPanel.set_influences`, ...).  Its bone list (:class:`widgets.bone_list.BoneList`) and
the enabled state of the angles follow the document's rig and joint selection once
:meth:`RigPanel.observe` is given the document.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

import numpy as np
from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDockWidget,
    QDoubleSpinBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QScrollArea,
    QSlider,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from geometry.skeleton import NodeKind, Skeleton
from widgets.bone_list import BoneList, SelectionModel
from widgets.skeleton_view import KIND_COLORS

logger = logging.getLogger(__name__)

#: binding methods offered (the geometry names and what the user reads)
METHODS: tuple[tuple[str, str], ...] = (("domain", "Domain balls (paper)"), ("heat", "Bone heat"))


def skeleton_summary(skeleton: Skeleton | None) -> str:
    """The skeleton's line of the dock: its nodes by kind, links and root."""
    if skeleton is None:
        return "No skeleton"
    counts = np.bincount(skeleton.kinds, minlength=3)
    return (
        f"Skeleton: {skeleton.n_nodes} nodes ({counts[NodeKind.END]} end, "
        f"{counts[NodeKind.JOINT]} joint, {counts[NodeKind.CONNECTION]} connection), "
        f"{len(skeleton.linkages)} links, root node {skeleton.root}"
    )


def _legend_html() -> str:
    parts = []
    for kind in (NodeKind.END, NodeKind.JOINT, NodeKind.CONNECTION):
        r, g, b = KIND_COLORS[int(kind)]
        parts.append(f'<span style="color:#{r:02x}{g:02x}{b:02x}">&#9679;</span> '
                     f"{kind.name.lower()}")
    return "&nbsp;&nbsp;".join(parts)


class RigPanel(QDockWidget):
    """Dock with the rig stage's controls.

    Signals
    -------
    extract_requested(), bind_requested(), reset_pose_requested(), reset_stretch_requested()
    bone_selected(int)
        A joint was picked in the list (``-1``: none).
    weight_view_toggled(bool), rest_pose_toggled(bool)
    rotation_edited(int, float, float, float)
        The joint and its new local rotation as XYZ Euler angles in degrees (slider gizmo: the
        values of one drag are one edit).
    rotation_entered(int, float, float, float)
        The same for an angle typed in a spin box (an edit of its own).
    """

    extract_requested = Signal()
    bind_requested = Signal()
    reset_pose_requested = Signal()
    reset_stretch_requested = Signal()
    bone_selected = Signal(int)
    weight_view_toggled = Signal(bool)
    rest_pose_toggled = Signal(bool)
    rotation_edited = Signal(int, float, float, float)
    rotation_entered = Signal(int, float, float, float)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__("Rig", parent)
        self.setObjectName("RigDock")
        body = QWidget()
        lay = QVBoxLayout(body)
        lay.setContentsMargins(6, 6, 6, 6)

        self.extract_button = QPushButton("Extract Skeleton", body)
        self.extract_button.clicked.connect(self.extract_requested)
        lay.addWidget(self.extract_button)
        self.skeleton_label = QLabel("No skeleton", body)
        self.skeleton_label.setWordWrap(True)
        lay.addWidget(self.skeleton_label)
        self.legend_label = QLabel(_legend_html(), body)
        self.legend_label.setToolTip("Node colours in the 3D view; the root is ringed in white")
        lay.addWidget(self.legend_label)

        bind_box = QGroupBox("Skin binding", body)
        form = QFormLayout(bind_box)
        self.method_combo = QComboBox(bind_box)
        for key, label in METHODS:
            self.method_combo.addItem(label, key)
        form.addRow("Method", self.method_combo)
        self.bones_spin = QSpinBox(bind_box)
        self.bones_spin.setRange(0, 12)
        self.bones_spin.setSpecialValueText("auto")
        self.bones_spin.setToolTip("Bones per limb (linkage); auto follows the limb's bending")
        form.addRow("Bones per limb", self.bones_spin)
        self.influences_spin = QSpinBox(bind_box)
        self.influences_spin.setRange(1, 8)
        self.influences_spin.setValue(4)
        form.addRow("Max influences", self.influences_spin)
        self.bind_button = QPushButton("Bind Skin", bind_box)
        self.bind_button.clicked.connect(self.bind_requested)
        form.addRow(self.bind_button)
        lay.addWidget(bind_box)

        lay.addWidget(QLabel("Bones", body))
        self.bone_list = BoneList(body)
        self.bone_list.joint_picked.connect(self._on_row)
        lay.addWidget(self.bone_list, 1)

        view_row = QHBoxLayout()
        self.weight_check = QCheckBox("Weights", body)
        self.weight_check.setToolTip("Colour the mesh by the selected bone's weights (W); "
                                     "click the mesh to list a vertex's influences")
        self.weight_check.toggled.connect(self.weight_view_toggled)
        self.rest_check = QCheckBox("Rest pose", body)
        self.rest_check.setToolTip("Show the rest (dress) pose instead of the current pose (P)")
        self.rest_check.toggled.connect(self.rest_pose_toggled)
        view_row.addWidget(self.weight_check)
        view_row.addWidget(self.rest_check)
        lay.addLayout(view_row)

        self.influence_label = QLabel("", body)
        self.influence_label.setWordWrap(True)
        self.influence_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        lay.addWidget(self.influence_label)

        rot_box = QGroupBox("Rotate bone (local X / Y / Z, degrees)", body)
        rot_form = QFormLayout(rot_box)
        self.rotation_sliders: list[QSlider] = []
        #: the angles in degrees beside the sliders; a typed angle is one edit of its own
        self.rotation_spins: list[QDoubleSpinBox] = []
        for axis in "XYZ":
            s = QSlider(Qt.Orientation.Horizontal, rot_box)
            s.setRange(-180, 180)
            s.setSingleStep(5)
            s.setPageStep(15)
            s.valueChanged.connect(self._on_slider)
            spin = QDoubleSpinBox(rot_box)
            spin.setRange(-180.0, 180.0)
            spin.setDecimals(1)
            spin.setSingleStep(1.0)
            spin.setSuffix("°")
            spin.setKeyboardTracking(False)  # one value when typing ends, not one per key
            spin.setToolTip(f"Local {axis} angle of the selected bone: type a value, Enter")
            spin.valueChanged.connect(self._on_spin)
            row = QHBoxLayout()
            row.addWidget(s, 1)
            row.addWidget(spin)
            rot_form.addRow(axis, row)
            self.rotation_sliders.append(s)
            self.rotation_spins.append(spin)
        stretch_row = QHBoxLayout()
        self.stretch_label = QLabel("", rot_box)
        self.stretch_label.setToolTip(
            "Length of the bone ending at the selected joint over its rest length "
            "(Mode > Stretch Limbs changes it when you sketch)"
        )
        self.reset_stretch_button = QPushButton("Reset Stretch", rot_box)
        self.reset_stretch_button.setToolTip(
            "Rest length for the selected bone's limb (every bone when none is selected)"
        )
        self.reset_stretch_button.clicked.connect(self.reset_stretch_requested)
        stretch_row.addWidget(self.stretch_label, 1)
        stretch_row.addWidget(self.reset_stretch_button)
        rot_form.addRow("Stretch", stretch_row)
        self.reset_button = QPushButton("Reset Pose", rot_box)
        self.reset_button.clicked.connect(self.reset_pose_requested)
        rot_form.addRow(self.reset_button)
        lay.addWidget(rot_box)
        # in a scroll area, so the dock never forces a small window taller
        scroll = QScrollArea(self)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QScrollArea.Shape.NoFrame)
        scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        scroll.setWidget(body)
        self.setWidget(scroll)
        #: the selected joint's bone length factor (None: no pose); set by the application
        self.stretch_provider: Callable[[int], float | None] | None = None
        self.set_bones(())

    # -- options ---------------------------------------------------------------------------------
    def method(self) -> str:
        return str(self.method_combo.currentData())

    def set_method(self, method: str) -> None:
        i = self.method_combo.findData(method)
        if i >= 0:
            self.method_combo.setCurrentIndex(i)

    def bones_per_limb(self) -> int | None:
        """Bones per linkage, None for automatic."""
        v = self.bones_spin.value()
        return None if v == 0 else int(v)

    def max_influences(self) -> int:
        return int(self.influences_spin.value())

    # -- display ---------------------------------------------------------------------------------
    def observe(self, model: SelectionModel) -> None:
        """Follow ``model``'s rig (the bone list, what is enabled) and its joint selection."""
        self.bone_list.observe(model)

        def on_rig() -> None:
            rig = model.state.rig
            self._enable(rig is not None and rig.n_joints > 0)

        model.rig_changed.connect(on_rig)
        model.selection_changed.connect(lambda: self.select_bone(self.bone_list.currentRow()))
        on_rig()

    @property
    def _joint(self) -> int:
        return self.bone_list.currentRow()

    def set_skeleton_text(self, text: str) -> None:
        self.skeleton_label.setText(text)

    def set_bones(self, names: Sequence[str]) -> None:
        """Show these joints, none selected (no signal)."""
        self.bone_list.set_names(names)
        self._enable(bool(names))

    def _enable(self, has: bool) -> None:
        for w in (*self.rotation_sliders, *self.rotation_spins, self.reset_button,
                  self.reset_stretch_button, self.weight_check):
            w.setEnabled(has)
        self.select_bone(self._joint)
        self.set_rotation(None)

    def select_bone(self, joint: int | None) -> None:
        """Show ``joint`` as selected (no signal)."""
        j = -1 if joint is None else int(joint)
        self.bone_list.show_joint(j)
        for s in (*self.rotation_sliders, *self.rotation_spins):
            s.setEnabled(j >= 0)

    @property
    def selected_bone(self) -> int:
        return self._joint

    def set_rotation(self, euler_deg: Sequence[float] | None) -> None:
        """Show a joint's local rotation on the sliders (no signal), and its bone's stretch.

        The stretch comes from :attr:`stretch_provider`: the rotation is shown on every pose
        and selection change, and so is the length factor.
        """
        vals = (0.0, 0.0, 0.0) if euler_deg is None else tuple(euler_deg)
        for s, spin, v in zip(self.rotation_sliders, self.rotation_spins, vals, strict=True):
            with QSignalBlocker(s), QSignalBlocker(spin):
                s.setValue(round(float(v)))
                spin.setValue(float(v))
        factor = None
        if self.stretch_provider is not None and self._joint >= 0:
            factor = self.stretch_provider(self._joint)
        self.set_stretch(factor)

    def set_stretch(self, factor: float | None) -> None:
        """Show the selected bone's length factor (``None``: no bone selected)."""
        self.stretch_label.setText("" if factor is None else f"{factor:.2f}×")

    def set_influences(self, text: str) -> None:
        self.influence_label.setText(text)

    # -- intents ---------------------------------------------------------------------------------
    def _on_row(self, row: int) -> None:
        for s in (*self.rotation_sliders, *self.rotation_spins):
            s.setEnabled(row >= 0)
        self.bone_selected.emit(int(row))

    def _on_slider(self, _value: int) -> None:
        for s, spin in zip(self.rotation_sliders, self.rotation_spins, strict=True):
            if round(spin.value()) != s.value():  # a typed 12.5 stays 12.5 beside a 12 slider
                with QSignalBlocker(spin):
                    spin.setValue(float(s.value()))
        if self._joint < 0:
            return
        x, y, z = (float(s.value()) for s in self.rotation_spins)
        self.rotation_edited.emit(self._joint, x, y, z)

    def _on_spin(self, _value: float) -> None:
        for s, spin in zip(self.rotation_sliders, self.rotation_spins, strict=True):
            with QSignalBlocker(s):
                s.setValue(round(spin.value()))
        if self._joint < 0:
            return
        x, y, z = (float(s.value()) for s in self.rotation_spins)
        self.rotation_entered.emit(self._joint, x, y, z)
