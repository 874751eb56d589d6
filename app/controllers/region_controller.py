"""The Select Region tool: a lasso or brush over the mesh picks the smoothing region.

While the tool is on, a :class:`widgets.region_select.ToolCapture` covers the viewport and takes
the mouse.  A finished stroke selects the front-facing vertices of the displayed (posed) mesh
whose projections fall inside the lasso, or under the brush (:func:`geometry.region.screen_select`);
without a modifier it replaces the selection, with Shift it adds, with Ctrl it removes.  Each
stroke that changes the selection is one undo command (it also makes Selection the region); a
stroke that would leave the selection empty says so and changes nothing.

The region (the selection or the joints, with its fall-off) is shown as vertex colours while the
tool is on or while the region is not Everywhere.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (smoothing restricted to a region).
"""

from __future__ import annotations

import logging

import numpy as np
from PySide6.QtCore import Qt

from app.commands.deform_commands import SelectRegionCommand
from app.controllers.context import ControllerContext
from app.controllers.dock_tool import DockTool
from geometry.camera import CameraState
from geometry.errors import DualPoseError
from geometry.region import region_weights, screen_select
from widgets.deform_panel import DeformPanel
from widgets.region_select import RegionColors

logger = logging.getLogger(__name__)


class RegionController(DockTool):
    """Select Region tool and the region's vertex colours.

    Parameters
    ----------
    ctx : ControllerContext
    panel : DeformPanel
        The Deformation dock: the tool's button, its lasso or brush, the message line.
    """

    NAME = "region"
    SHAPE = "lasso"
    CLICK_HINT = "Drag a lasso around part of the mesh; nothing changed."
    START_HINT = ("Select Region: drag a lasso over the mesh (Shift adds, Ctrl removes); "
                  "click the button again to navigate")

    def __init__(self, ctx: ControllerContext, panel: DeformPanel) -> None:
        super().__init__(ctx, panel)
        self.colors = RegionColors(self.viewport)
        panel.select_shape.currentIndexChanged.connect(self._on_shape)
        self.document.smoothing_changed.connect(self.refresh_colors)
        self.document.mesh_changed.connect(self._on_mesh_changed)
        self.document.rig_changed.connect(self.refresh_colors)

    # -- the tool (the Reference Curve tool goes off) --------------------------------------------
    def refusal(self) -> str | None:
        return "Open a mesh first." if self.document.state.mesh is None else None

    def _toggled(self) -> None:
        self.refresh_colors()

    def _on_shape(self, _index: int) -> None:
        self.capture.shape = str(self.panel.select_shape.currentData())

    def _on_stroke(self, points: np.ndarray, camera: CameraState) -> None:
        poly = self.viewport.mesh_data
        if poly is None:
            return
        mods = self.capture.modifiers
        op = "replace"
        if mods & Qt.KeyboardModifier.ShiftModifier:
            op = "add"
        elif mods & Qt.KeyboardModifier.ControlModifier:
            op = "remove"
        sm = self.document.state.smoothing
        try:
            picked = screen_select(
                np.asarray(poly.points, dtype=np.float64),
                np.asarray(poly.point_data["Normals"], dtype=np.float64), camera, points,
                shape=self.capture.shape, brush_radius=self.capture.brush_radius,
                previous=np.asarray(sm.selection, dtype=np.int64), op=op,
            )
        except DualPoseError as exc:
            self.status(f"Cannot select: {exc}")
            return
        selection = tuple(int(i) for i in picked)
        if selection == sm.selection and sm.region == "SELECTION":
            self.status("The selection is unchanged.")
            return
        if not selection:
            what = "would leave no vertex" if op == "remove" else "holds no vertex of the mesh"
            message = (f"The stroke {what} (only front-facing vertices count): the smoothing "
                       "region is unchanged.")
            self.panel.set_message(message, error=True)
            self.status(message)
            return
        text = {"replace": "Select", "add": "Add to selection", "remove": "Remove from selection"}
        try:
            cmd = SelectRegionCommand(self.document, selection,
                                      f"{text[op]} ({len(selection):,} vertices)")
        except DualPoseError as exc:
            self.refuse(str(exc))
            return
        self.push(cmd)
        self.status(f"{len(selection):,} vertices selected for smoothing")

    # -- colours ---------------------------------------------------------------------------------
    def _on_mesh_changed(self) -> None:
        self.colors.show(None)  # the viewport made a new mesh: its points are new
        self.refresh_colors()

    def refresh_colors(self) -> None:
        """Tint the region (with its fall-off) while the tool is on or the region is set."""
        s = self.document.state
        sm = s.smoothing
        weights = None
        if s.mesh is not None and (self.active or sm.region != "EVERYWHERE"):
            mode = sm.region
            if self.active and mode == "EVERYWHERE":
                mode = "SELECTION"  # while selecting, show what a switch to Selection gives
            if mode == "SELECTION" and not sm.selection:
                weights = np.zeros(s.mesh.n_vertices)
            else:
                try:
                    weights = region_weights(
                        mode, s.mesh.faces, s.mesh.vertices, rig=s.rig,
                        selection=np.asarray(sm.selection, dtype=np.int64),
                        falloff=int(sm.falloff))
                except DualPoseError:
                    weights = None
        self.colors.show(weights)
        self.viewport.render()
