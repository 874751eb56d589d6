"""The Deformation dock (method, Taubin λ/μ, iterations, smoothing region, coarse size, the
region and reference-curve tools) and the coarse wireframe.

:class:`DeformPanel` only shows values and emits intents; a controller turns them into undo
commands and calls :meth:`DeformPanel.set_settings` when the document changes.
:class:`CoarseWireframe` draws a coarse mesh as a wireframe over the viewport's fine mesh.
"""

from __future__ import annotations

import itertools
import logging
from typing import TYPE_CHECKING

import numpy as np
import pyvista as pv
from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QDockWidget,
    QDoubleSpinBox,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSlider,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from geometry.deform import Method
from geometry.types import FloatArray, IntArray

if TYPE_CHECKING:
    from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

#: (method, label) of each method, in the order the combo box lists them
METHOD_LABELS: tuple[tuple[Method, str], ...] = (
    (Method.LBS, "Linear blend skinning"),
    (Method.DQS, "Dual-quaternion skinning"),
    (Method.TAUBIN_FULL, "Full-resolution Taubin"),
    (Method.DUAL_RESOLUTION, "Dual-resolution (paper)"),
)
#: (document name, label) of the dual-resolution fine-mesh rebuilds
REBUILD_LABELS: tuple[tuple[str, str], ...] = (
    ("correction", "Coarse skin + smoothing correction"),
    ("displacement", "Displacement map (paper)"),
)
MAX_ITERATIONS = 50
#: (document name, label) of each smoothing region
REGION_LABELS: tuple[tuple[str, str], ...] = (
    ("EVERYWHERE", "Everywhere"),
    ("JOINTS", "Joints"),
    ("SELECTION", "Selection"),
)
MAX_FALLOFF = 20
WIREFRAME_COLOR = "#1f5fbf"

_gestures = itertools.count(1)


class DeformPanel(QDockWidget):
    """Settings of the deformation pipeline.

    Signals
    -------
    setting_edited(str, object, int)
        A field of the settings (``method``, ``iterations``, ``lam``, ``mu``,
        ``coarse_fraction``, ``rebuild``, ``keep_volume``), its new value and a gesture id
        (one per slider drag, 0 for a single edit).
    show_coarse_toggled(bool)
    refit_requested()
    region_tool_toggled(bool)
        The Select Region tool (lasso or brush over the mesh) on or off.
    reference_tool_toggled(bool)
        The Reference Curve tool (sketch mode) on or off.
    clear_references_requested()
    """

    setting_edited = Signal(str, object, int)
    show_coarse_toggled = Signal(bool)
    refit_requested = Signal()
    region_tool_toggled = Signal(bool)
    reference_tool_toggled = Signal(bool)
    clear_references_requested = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__("Deformation", parent)
        self.setObjectName("DeformDock")
        body = QWidget(self)
        form = QFormLayout()
        self.method = QComboBox(body)
        for name, label in METHOD_LABELS:
            self.method.addItem(label, name.name)  # the name: Qt would keep a plain str
        self.method.setToolTip("How a pose becomes the displayed skin")
        form.addRow("Method", self.method)

        self.iterations = QSlider(Qt.Orientation.Horizontal, body)
        self.iterations.setRange(0, MAX_ITERATIONS)
        self.iterations_box = QSpinBox(body)
        self.iterations_box.setRange(0, MAX_ITERATIONS)
        row = QHBoxLayout()
        row.addWidget(self.iterations, 1)
        row.addWidget(self.iterations_box)
        form.addRow("Iterations", row)

        self.lam = QDoubleSpinBox(body)
        self.lam.setRange(0.01, 0.99)
        self.lam.setDecimals(3)
        self.lam.setSingleStep(0.01)
        self.lam.setToolTip("Taubin's shrinking step λ (paper: 0.5)")
        self.mu = QDoubleSpinBox(body)
        self.mu.setRange(-1.5, -0.01)
        self.mu.setDecimals(3)
        self.mu.setSingleStep(0.01)
        self.mu.setToolTip("Taubin's inflating step μ; the pass band 1/λ + 1/μ must be positive "
                           "(paper: -0.526)")
        for box in (self.lam, self.mu):
            box.setKeyboardTracking(False)  # one edit per Enter or focus change, not per key
        form.addRow("λ", self.lam)
        form.addRow("μ", self.mu)

        self.rebuild = QComboBox(body)
        for name, label in REBUILD_LABELS:
            self.rebuild.addItem(label, name)
        self.rebuild.setToolTip(
            "Dual resolution: how the fine mesh follows the smoothed coarse mesh. The coarse "
            "skin plus the smoothing's correction keeps the joints' volume; the paper's "
            "displacement map rebuilds every fine vertex on the coarse surface")
        form.addRow("Fine mesh", self.rebuild)
        self.keep_volume = QCheckBox("Hold joint volume", body)
        self.keep_volume.setToolTip(
            "Dual resolution: after the smoothing, each joint's patch of the coarse mesh is "
            "moved along its normals until it has its rest volume (no collapsed elbows, no "
            "bulging knees)")
        form.addRow("", self.keep_volume)

        self.coarse = QDoubleSpinBox(body)
        self.coarse.setRange(0.5, 50.0)
        self.coarse.setDecimals(1)
        self.coarse.setSuffix(" % of faces")
        self.coarse.setKeyboardTracking(False)
        self.coarse.setToolTip("Target size of the coarse mesh (paper: 2-5 %; small meshes keep "
                               "at least 2000 faces so that every limb survives)")
        form.addRow("Coarse size", self.coarse)

        self.region = QComboBox(body)
        for name, label in REGION_LABELS:
            self.region.addItem(label, name)
        self.region.setToolTip("Where the smoothing acts: the whole skin, around the joints, or "
                               "the vertices you select (Select Region)")
        form.addRow("Smooth", self.region)
        self.falloff = QSpinBox(body)
        self.falloff.setRange(0, MAX_FALLOFF)
        self.falloff.setSuffix(" rings")
        self.falloff.setKeyboardTracking(False)
        self.falloff.setToolTip("Width of the region's smooth border, in edge rings")
        form.addRow("Fall-off", self.falloff)
        self.select_tool = QPushButton("Select Region", body)
        self.select_tool.setCheckable(True)
        self.select_tool.setToolTip("Drag a lasso (or brush) over the mesh: replaces the "
                                    "selection; Shift adds, Ctrl removes")
        self.select_shape = QComboBox(body)
        self.select_shape.addItem("Lasso", "lasso")
        self.select_shape.addItem("Brush", "brush")
        row = QHBoxLayout()
        row.addWidget(self.select_tool, 1)
        row.addWidget(self.select_shape)
        form.addRow("", row)
        self.reference_tool = QPushButton("Reference Curve", body)
        self.reference_tool.setCheckable(True)
        self.reference_tool.setToolTip("Sketch mode: draw a curve beside a limb; the smoothed "
                                       "limb keeps that silhouette (paper IV-B)")
        self.clear_references = QPushButton("Clear", body)
        self.clear_references.setToolTip("Clear Reference Curves")
        row = QHBoxLayout()
        row.addWidget(self.reference_tool, 1)
        row.addWidget(self.clear_references)
        form.addRow("", row)
        self.region_label = QLabel(body)
        self.region_label.setWordWrap(True)
        form.addRow("", self.region_label)

        self.show_coarse = QCheckBox("Show coarse mesh", body)
        self.show_coarse.setToolTip("The coarse mesh as a wireframe over the fine one")
        self.refit = QPushButton("Refit Skin to Key-Poses", body)
        self.refit.setToolTip("Least-squares skin weights that make plain LBS reproduce the "
                              "smoothed key-poses (paper IV-C)")
        self.message = QLabel(body)
        self.message.setWordWrap(True)
        self.state_label = QLabel(body)
        self.state_label.setWordWrap(True)

        layout = QVBoxLayout(body)
        layout.addLayout(form)
        layout.addWidget(self.show_coarse)
        layout.addWidget(self.refit)
        layout.addWidget(self.state_label)
        layout.addWidget(self.message)
        layout.addStretch(1)
        self.setWidget(body)

        self._gesture = 0
        self.method.currentIndexChanged.connect(
            lambda _i: self.setting_edited.emit("method", Method[self.method.currentData()], 0)
        )
        self.rebuild.currentIndexChanged.connect(
            lambda _i: self.setting_edited.emit("rebuild", self.rebuild.currentData(), 0)
        )
        self.keep_volume.toggled.connect(
            lambda on: self.setting_edited.emit("keep_volume", bool(on), 0)
        )
        self.iterations.sliderPressed.connect(self._start_gesture)
        self.iterations.sliderReleased.connect(self._end_gesture)
        self.iterations.valueChanged.connect(self._on_iterations)
        self.iterations_box.valueChanged.connect(self._on_iterations_box)
        self.lam.valueChanged.connect(lambda v: self.setting_edited.emit("lam", float(v), 0))
        self.mu.valueChanged.connect(lambda v: self.setting_edited.emit("mu", float(v), 0))
        self.coarse.valueChanged.connect(
            lambda v: self.setting_edited.emit("coarse_fraction", float(v) / 100.0, 0)
        )
        self.show_coarse.toggled.connect(self.show_coarse_toggled)
        self.region.currentIndexChanged.connect(
            lambda _i: self.setting_edited.emit("region", self.region.currentData(), 0)
        )
        self.falloff.valueChanged.connect(lambda v: self.setting_edited.emit("falloff", int(v), 0))
        self.select_tool.toggled.connect(self.region_tool_toggled)
        self.reference_tool.toggled.connect(self.reference_tool_toggled)
        self.clear_references.clicked.connect(
            lambda _c=False: self.clear_references_requested.emit()
        )
        self.refit.clicked.connect(lambda _c=False: self.refit_requested.emit())

    # -- intents ---------------------------------------------------------------------------------
    def _start_gesture(self) -> None:
        self._gesture = next(_gestures)

    def _end_gesture(self) -> None:
        self._gesture = 0

    @property
    def dragging(self) -> bool:
        """A slider of the panel is being dragged."""
        return self._gesture != 0

    def _on_iterations(self, value: int) -> None:
        with QSignalBlocker(self.iterations_box):
            self.iterations_box.setValue(value)
        self.setting_edited.emit("iterations", int(value), self._gesture)

    def _on_iterations_box(self, value: int) -> None:
        with QSignalBlocker(self.iterations):
            self.iterations.setValue(value)
        self.setting_edited.emit("iterations", int(value), 0)

    # -- view ------------------------------------------------------------------------------------
    def set_settings(
        self, method: Method, iterations: int, lam: float, mu: float, coarse_fraction: float,
        *, region: str = "EVERYWHERE", falloff: int = 3, selected: int = 0, references: int = 0,
        rebuild: str = "correction", keep_volume: bool = True,
    ) -> None:
        """Show the document's settings (emits nothing)."""
        widgets = (self.method, self.iterations, self.iterations_box, self.lam, self.mu,
                   self.coarse, self.region, self.falloff, self.rebuild, self.keep_volume)
        blockers = [QSignalBlocker(w) for w in widgets]
        i = self.method.findData(method.name)
        self.method.setCurrentIndex(max(i, 0))
        self.iterations.setValue(int(iterations))
        self.iterations_box.setValue(int(iterations))
        self.lam.setValue(float(lam))
        self.mu.setValue(float(mu))
        self.coarse.setValue(100.0 * float(coarse_fraction))
        self.region.setCurrentIndex(max(self.region.findData(region), 0))
        self.falloff.setValue(int(falloff))
        self.rebuild.setCurrentIndex(max(self.rebuild.findData(rebuild), 0))
        self.keep_volume.setChecked(bool(keep_volume))
        del blockers
        self.falloff.setEnabled(region != "EVERYWHERE")
        self.clear_references.setEnabled(references > 0)
        self.region_label.setText(
            f"{selected:,} vertices selected · {references} reference curve"
            f"{'' if references == 1 else 's'}"
        )
        smooth = method in (Method.TAUBIN_FULL, Method.DUAL_RESOLUTION)
        for w in (self.iterations, self.iterations_box, self.lam, self.mu):
            w.setEnabled(smooth)
        dual = method is Method.DUAL_RESOLUTION
        self.coarse.setEnabled(dual)
        self.rebuild.setEnabled(dual)
        self.keep_volume.setEnabled(dual)

    def set_tool_checked(self, name: str, on: bool) -> None:
        """Show whether a tool (``"region"`` or ``"reference"``) is on.

        A button that changes emits its ``toggled`` (menu actions follow it); the tool intents
        are idempotent, so this does not loop."""
        button = self.select_tool if name == "region" else self.reference_tool
        button.setChecked(bool(on))

    def set_message(self, text: str, *, error: bool = False) -> None:
        self.message.setStyleSheet("color: #c03020;" if error else "")
        self.message.setText(text)

    def set_state(self, text: str) -> None:
        self.state_label.setText(text)


class CoarseWireframe:
    """A coarse mesh drawn as a wireframe in a :class:`widgets.viewport.Viewport`.

    Points move in place (:meth:`update_points`), like the fine mesh's.
    """

    NAME = "coarse_wireframe"

    def __init__(self, viewport: Viewport) -> None:
        self.viewport = viewport
        self._poly: pv.PolyData | None = None
        self._actor = None
        self.visible = False
        self.surface = False

    @property
    def shown(self) -> bool:
        return self._actor is not None and self.visible

    @property
    def mesh_data(self) -> pv.PolyData | None:
        return self._poly

    def set_mesh(self, vertices: FloatArray | None, faces: IntArray | None) -> None:
        """A new coarse mesh (None removes it); does not render."""
        plotter = self.viewport.plotter
        plotter.remove_actor(self.NAME, render=False)
        self._actor = None
        self._poly = None
        if vertices is None or faces is None:
            return
        poly = pv.PolyData.from_regular_faces(
            np.asarray(vertices, dtype=np.float32), np.asarray(faces, dtype=np.int64)
        )
        self._poly = poly
        self._actor = plotter.add_mesh(
            poly, name=self.NAME, style="wireframe", color=WIREFRAME_COLOR, line_width=1,
            lighting=False, pickable=False, render=False, reset_camera=False,
        )
        self._actor.SetVisibility(self.visible)
        self.set_surface(self.surface)

    def set_visible(self, visible: bool) -> None:
        """Show or hide; does not render."""
        self.visible = bool(visible)
        if self._actor is not None:
            self._actor.SetVisibility(self.visible)

    def set_surface(self, surface: bool, color: str = "#d8c8b0") -> None:
        """Draw shaded faces (a stand-in for the fine mesh while it moves) or the wireframe."""
        self.surface = bool(surface)
        if self._actor is None:
            return
        prop = self._actor.GetProperty()
        if surface:
            prop.SetRepresentationToSurface()
            prop.SetColor(pv.Color(color).float_rgb)
            prop.SetLighting(True)
        else:
            prop.SetRepresentationToWireframe()
            prop.SetColor(pv.Color(WIREFRAME_COLOR).float_rgb)
            prop.SetLighting(False)

    def update_points(self, points: FloatArray) -> None:
        """Move the coarse vertices in place; does not render."""
        if self._poly is None:
            return
        self._poly.points[:] = np.asarray(points, dtype=np.float32)
        self._poly.GetPoints().Modified()
