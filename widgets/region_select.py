"""Tools over the viewport for the smoothing stage: the region lasso/brush, the region's vertex
colours and the reference curves' overlay.

- :class:`ToolCapture` is a :class:`widgets.stroke_capture.StrokeCapture` of its own, laid over
  the viewport's sketch overlay while its tool is on (so the posing strokes never see it).  It
  remembers the keyboard modifiers of the press (Shift adds to a selection, Ctrl removes) and
  draws a lasso closed, a brush with its width.
- :class:`RegionColors` tints the viewport's mesh by a per-vertex weight (the selection and its
  fall-off) as vertex colours on the mesh's own points, so they follow every pose.
- :class:`CurveOverlay` paints screen polylines (the reference curves) over the viewport.

Widgets only show and emit; what a stroke selects is decided by a controller.

References
----------
Chen, Wu, Lin, Su (2009), section IV-B (smoothing region, reference curve).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pyvista as pv
from PySide6.QtCore import Qt
from PySide6.QtGui import QColor, QMouseEvent, QPainter, QPaintEvent, QPen
from PySide6.QtWidgets import QWidget

from geometry.camera import CameraState
from geometry.types import FloatArray
from widgets.sketch_overlay import GeometryFollower, passive_overlay, screen_polygon
from widgets.stroke_capture import STROKE_WIDTH, StrokeCapture

if TYPE_CHECKING:
    from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

#: the selected region's tint (fully selected vertices), blended into the clay by the weight
REGION_COLOR = (0.95, 0.35, 0.15)
LASSO_COLOR = QColor(255, 90, 40)
#: reference curves: cyan, apart from the sketch guides' yellow, green and purple
REFERENCE_COLOR = QColor(40, 220, 240)
COLOR_ARRAY = "RegionColors"


class ToolCapture(StrokeCapture):
    """A stroke overlay for one tool, stacked over the viewport's own overlay.

    Parameters
    ----------
    camera_provider : callable
        Returns the viewport's :class:`CameraState`.
    parent : QWidget
        The viewport's render widget (``viewport.plotter``).
    follow : QWidget
        The overlay to cover (``viewport.strokes``): this one takes its geometry.
    shape : {"line", "lasso", "brush"}
        How the stroke is drawn.
    """

    def __init__(self, camera_provider: Callable[[], CameraState], parent: QWidget,
                 follow: QWidget, *, shape: str = "line") -> None:
        super().__init__(camera_provider, parent)
        self.shape = shape
        self.brush_radius = 12.0
        self.color = LASSO_COLOR
        #: keyboard modifiers held when the stroke started
        self.modifiers = Qt.KeyboardModifier.NoModifier
        self._follow = follow
        self._follower = GeometryFollower(self, follow)
        self.hide()

    def set_active(self, active: bool) -> None:
        """Shown on top and taking the mouse while the tool is on; hidden otherwise."""
        if active:
            self.setGeometry(self._follow.geometry())
            self.show()
            self.raise_()
        super().set_active(active)
        if not active:
            self.hide()

    def mousePressEvent(self, event: QMouseEvent) -> None:
        if event.button() == Qt.MouseButton.LeftButton:
            self.modifiers = event.modifiers()
        super().mousePressEvent(event)

    def stroke_pen(self) -> QPen:
        width = 2 * self.brush_radius if self.shape == "brush" else STROKE_WIDTH
        color = QColor(self.color)
        if self.shape == "brush":
            color.setAlpha(90)
        return QPen(color, width)

    def draw_stroke(self, painter: QPainter, pts: np.ndarray) -> None:
        if self.shape == "lasso":
            painter.drawPolygon(screen_polygon(pts))
        else:
            painter.drawPolyline(screen_polygon(pts))


class RegionColors:
    """Per-vertex tint of the viewport's mesh (a weight in ``[0, 1]`` per vertex), or none.

    The tint is an actor of its own over the faces the region touches.  It shares the mesh's
    points and normals (the same VTK arrays), so every in-place pose update moves it too, and it
    leaves the mesh actor's own colouring (the rig view's weight colours, X-ray) alone.  A new
    mesh (:meth:`Viewport.set_mesh`) drops it until :meth:`show` is called again.
    """

    NAME = "region_colors"

    def __init__(self, viewport: Viewport) -> None:
        self.viewport = viewport
        self.weights: FloatArray | None = None
        self._poly: pv.PolyData | None = None

    @property
    def actor(self) -> pv.Actor | None:
        return self.viewport.plotter.actors.get(self.NAME)

    def colors(self) -> np.ndarray | None:
        """The ``(n, 3) uint8`` colour of every vertex of the mesh, or None (no tint)."""
        if self._poly is None or self.weights is None:
            return None
        return np.asarray(self._poly.point_data[COLOR_ARRAY])

    def show(self, weights: FloatArray | None) -> None:
        """Tint by ``weights`` ``(n,)`` (None removes the tint); does not render."""
        from widgets.viewport import MESH_COLOR

        plotter = self.viewport.plotter
        plotter.remove_actor(self.NAME, render=False)
        self._poly = None
        self.weights = None
        mesh = self.viewport.mesh_data
        if mesh is None or weights is None or np.asarray(weights).shape != (mesh.n_points,):
            return
        w = np.clip(np.asarray(weights, dtype=np.float64), 0.0, 1.0)
        faces = np.asarray(mesh.regular_faces)
        touched = faces[w[faces].max(axis=1) > 0]
        if touched.size == 0:
            return
        rgb = (1.0 - w[:, None]) * np.asarray(MESH_COLOR) + w[:, None] * np.asarray(REGION_COLOR)
        poly = pv.PolyData()
        poly.SetPoints(mesh.GetPoints())  # shared: pose updates reach the tint
        poly.SetPolys(pv.CellArray.from_regular_cells(touched))
        poly.point_data[COLOR_ARRAY] = np.round(255 * rgb).astype(np.uint8)
        normals = mesh.GetPointData().GetNormals()
        if normals is not None:
            poly.GetPointData().SetNormals(normals)
        # Drawn after the mesh on the very same points: the depth test (less-or-equal) keeps
        # it in front without a polygon offset (whose mode is a global of VTK's mappers).
        plotter.add_mesh(
            poly, name=self.NAME, scalars=COLOR_ARRAY, rgb=True, smooth_shading=False,
            interpolation="gouraud", specular=0.15, diffuse=0.85, ambient=0.12,
            pickable=False, render=False, reset_camera=False,
        )
        self._poly = poly
        self.weights = w


class CurveOverlay(QWidget):
    """Screen polylines over the viewport (mouse-transparent), e.g. the reference curves.

    Parameters
    ----------
    under : QWidget
        The overlay to follow (``viewport.strokes``); this one stacks right over it.
    """

    def __init__(self, under: QWidget) -> None:
        super().__init__(under.parentWidget())
        self.lines: list[np.ndarray] = []
        self._follower = passive_overlay(self, under)
        self.show()

    def set_lines(self, lines: list[np.ndarray]) -> None:
        """Show these ``(k, 2)`` pixel polylines (NaN points dropped)."""
        out = []
        for line in lines:
            pts = np.asarray(line, dtype=np.float64).reshape(-1, 2)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if len(pts) >= 2:
                out.append(pts)
        self.lines = out
        self.update()

    def paintEvent(self, event: QPaintEvent) -> None:
        if not self.lines:
            return
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        pen = QPen(REFERENCE_COLOR, STROKE_WIDTH, Qt.PenStyle.DashLine)
        pen.setCapStyle(Qt.PenCapStyle.RoundCap)
        painter.setPen(pen)
        for pts in self.lines:
            painter.drawPolyline(screen_polygon(pts))
        painter.end()
