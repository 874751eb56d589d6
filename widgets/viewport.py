"""The 3D viewport: a pyvistaqt ``QtInteractor`` showing the character, a ground grid and axes.

Built for per-frame updates on software GL (Mesa llvmpipe): points are float32, normals are ours
(so :meth:`Viewport.update_points` changes arrays in place and the mapper re-uploads them — no
``smooth_shading`` copy, no normals filter), and anti-aliasing is a still-frame refinement: frames
rendered while the user drags the camera or while the mesh moves are drawn without it, and one
FXAA frame follows when things have been still for :data:`STILL_DELAY_MS` (FXAA costs several
times a plain frame on llvmpipe at 1280x720).  A :class:`widgets.stroke_capture.StrokeCapture`
overlay covers the view; in sketch mode it takes the mouse and the VTK interactor style is switched
off, so the camera stays still under a stroke.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Protocol

import numpy as np
import pyvista as pv
from PySide6.QtCore import QPoint, QSize, Qt, QTimer, Signal
from PySide6.QtGui import QImage, QPainter, QRegion, QResizeEvent
from PySide6.QtWidgets import QSizePolicy, QWidget
from pyvistaqt import QtInteractor
from vtkmodules.vtkInteractionStyle import vtkInteractorStyleUser

from geometry.camera import VIEW_ANGLE, CameraState, home_view
from geometry.normals import NormalsOperator, normals_precompute
from geometry.orientation import Orientation, axis_index, axis_vector
from geometry.types import FloatArray, IntArray
from widgets.stroke_capture import StrokeCapture

logger = logging.getLogger(__name__)

MESH_COLOR = (0.80, 0.74, 0.68)  # warm clay: shading reads well, no colour cast on the skin
GRID_COLOR = (0.44, 0.46, 0.50)
BACKGROUND_BOTTOM = (0.20, 0.21, 0.23)
BACKGROUND_TOP = (0.47, 0.50, 0.55)
#: quiet time after the last moving frame before the anti-aliased still frame is drawn
STILL_DELAY_MS = 250



class SkinSource(Protocol):
    """What :meth:`Viewport.show_skin` reads (as :class:`app.skin_model.SkinModel` has): the
    posed ``points`` ``(n, 3)`` or None, their ``normals`` or None, a psygnal ``skin_changed``."""

    skin_changed: Any
    points: FloatArray | None
    normals: FloatArray | None

def nice_step(length: float) -> float:
    """A 1-2-5 step that cuts ``length`` into about ten cells."""
    if not length > 0:
        return 1.0
    raw = length / 10.0
    e = 10.0 ** math.floor(math.log10(raw))
    return next(m * e for m in (1.0, 2.0, 5.0, 10.0) if m * e >= raw)


def ground_grid(lower: FloatArray, upper: FloatArray, up: str) -> pv.PolyData:
    """Grid lines on the ground plane under a bounding box.

    The plane lies at the box's lowest point along ``up`` (a signed axis name, ``"+y"``,
    ``"-z"``, ...); it spans twice the box's footprint, in 1-2-5 world-unit steps, centred
    under the box.
    """
    ui = axis_index(up)
    ground = float(lower[ui] if axis_vector(up)[ui] > 0 else upper[ui])
    a, b = (i for i in range(3) if i != ui)
    centre = (np.asarray(lower) + np.asarray(upper)) / 2.0
    span = float(max(upper[a] - lower[a], upper[b] - lower[b], 1e-9)) * 2.0
    step = nice_step(span)
    n = max(1, math.ceil(span / step / 2.0))
    ca, cb = (round(centre[i] / step) * step for i in (a, b))
    ticks = np.arange(-n, n + 1) * step
    pts: list[np.ndarray] = []
    for t in ticks:
        for fixed, moving, c_fixed, c_moving in ((a, b, ca, cb), (b, a, cb, ca)):
            p0 = np.zeros(3)
            p0[ui] = ground
            p0[fixed] = c_fixed + t
            p1 = p0.copy()
            p0[moving] = c_moving - n * step
            p1[moving] = c_moving + n * step
            pts += [p0, p1]
    points = np.asarray(pts, dtype=np.float32)
    k = len(points) // 2
    lines = np.column_stack([np.full(k, 2), 2 * np.arange(k), 2 * np.arange(k) + 1]).ravel()
    return pv.PolyData(points, lines=lines)


class _Interactor(QtInteractor):
    """A QtInteractor that leaves file drops to the window (which opens them as documents)."""

    def sizeHint(self) -> QSize:
        return QSize(640, 480)


class Viewport(QWidget):
    """The character's 3D view with a stroke-capture overlay.

    Signals
    -------
    camera_changed()
        The camera moved (user interaction ended, or :meth:`reset_view`), or the view was
        resized: what was projected to pixels needs projecting again.
    """

    camera_changed = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.plotter = _Interactor(self, multi_samples=0, auto_update=False)
        self.plotter.setAcceptDrops(False)
        self.plotter.set_background(BACKGROUND_BOTTOM, top=BACKGROUND_TOP)
        self.plotter.enable_lightkit()
        self.plotter.camera.view_angle = VIEW_ANGLE
        self._renderer = self.plotter.renderer
        self._renderer.SetUseFXAA(True)
        self._still_timer = QTimer(self)
        self._still_timer.setSingleShot(True)
        self._still_timer.setInterval(STILL_DELAY_MS)
        self._still_timer.timeout.connect(self.render_still)
        self.plotter.add_axes(interactive=False, line_width=2, labels_off=False)
        iren = self.plotter.iren
        # pyvista binds 'q' to closing the plotter and VTK's style binds w/s/e/3/...:
        # keys belong to the window's actions here.
        iren.clear_key_event_callbacks()
        iren.interactor.RemoveObservers("CharEvent")
        iren.interactor.AddObserver("StartInteractionEvent", self._on_interaction_start)
        iren.interactor.AddObserver("EndInteractionEvent", self._on_interaction_end)
        self._navigate_style = iren.interactor.GetInteractorStyle()
        self._still_style = vtkInteractorStyleUser()

        self.strokes = StrokeCapture(self.camera_state, self.plotter)
        self.strokes.stroke_started.connect(self._on_stroke_started)
        # keyboard focus on the view goes to the overlay (Esc cancels a stroke there); the
        # window's shortcuts (Ctrl+Z, ...) stay live because the overlay claims no shortcuts
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setFocusProxy(self.strokes)

        self._poly: pv.PolyData | None = None
        self._normals_op: NormalsOperator | None = None
        self._grid_actor = None
        self._grid_visible = True
        self._axes_visible = True
        self._orientation = Orientation()
        self._bounds: tuple[FloatArray, FloatArray] | None = None
        self._sketch = False

    # -- layout --------------------------------------------------------------------------------
    def resizeEvent(self, event: QResizeEvent) -> None:
        super().resizeEvent(event)
        self.plotter.setGeometry(self.rect())
        self.strokes.setGeometry(self.plotter.rect())
        if event.oldSize() != event.size():
            self.camera_changed.emit()  # the same camera projects to other pixels now

    def sizeHint(self) -> QSize:
        return QSize(640, 480)

    # -- mesh ------------------------------------------------------------------------------------
    @property
    def orientation(self) -> Orientation:
        """The character's up axis and facing: the ground grid and Home follow it."""
        return self._orientation

    @property
    def mesh_data(self) -> pv.PolyData | None:
        """The rendered polydata (float32 points, ``Normals`` point array), or None."""
        return self._poly

    def set_mesh(self, vertices: FloatArray | None, faces: IntArray | None,
                 orientation: Orientation | None = None) -> None:
        """Show a new mesh (None clears the view), standing along ``orientation`` (default:
        Y up, facing +Z), and frame it."""
        self._orientation = orientation or Orientation()
        self.plotter.remove_actor("mesh", render=False)
        self._remove_grid()
        self._poly = None
        self._normals_op = None
        if vertices is None or faces is None or len(faces) == 0:
            self._bounds = None
            self.render()
            return
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64)
        self._normals_op = normals_precompute(f, len(v))
        poly = pv.PolyData.from_regular_faces(v.astype(np.float32), f)
        poly.point_data["Normals"] = self._normals_op(v).astype(np.float32)
        poly.point_data.active_normals_name = "Normals"
        self._poly = poly
        self.plotter.add_mesh(
            poly,
            name="mesh",
            color=MESH_COLOR,
            smooth_shading=False,  # True renders a copy: in-place updates would never show
            interpolation="gouraud",
            specular=0.15,
            specular_power=20.0,
            diffuse=0.85,
            ambient=0.12,
            render=False,
            reset_camera=False,
        )
        self._bounds = (v.min(axis=0), v.max(axis=0))
        self._add_grid()
        self.reset_view()

    def update_points(self, points: FloatArray, normals: FloatArray | None = None) -> None:
        """Move the mesh's vertices in place (same connectivity), for per-frame deformation.

        Parameters
        ----------
        points : (n, 3) float
            New positions.
        normals : (n, 3) float, optional
            Their unit normals; computed from ``points`` (sparse, precomputed) when omitted.
        """
        if self._poly is None or self._normals_op is None:
            raise RuntimeError("update_points() needs a mesh: call set_mesh() first")
        pts = np.asarray(points)
        if pts.shape != (self._poly.n_points, 3):
            raise ValueError(f"points must have shape ({self._poly.n_points}, 3), got {pts.shape}")
        if normals is None:
            normals = self._normals_op(pts)
        vtk_points = self._poly.GetPoints()
        self._poly.points[:] = pts  # writes into the VTK array: no new buffer
        vtk_points.Modified()
        nrm = self._poly.point_data["Normals"]
        nrm[:] = normals
        self._poly.GetPointData().GetNormals().Modified()
        self.render()

    def show_skin(self, model: SkinSource) -> None:
        """Show ``model``'s posed mesh from now on: on each of its ``skin_changed`` the mesh's
        points move in place (with its normals when it has them) and the view renders.

        The view connects with a lower priority than the default, so the overlays that follow
        the same signal without rendering (bones, the coarse wireframe) are moved first and a
        pose costs one render.
        """

        def on_skin_changed() -> None:
            points = model.points
            if points is not None and self._poly is not None and \
                    len(points) == self._poly.n_points:
                self.update_points(points, model.normals)  # renders
            else:
                self.render()

        model.skin_changed.connect(on_skin_changed, priority=-1)

    # -- grid and axes ---------------------------------------------------------------------------
    def set_orientation(self, orientation: Orientation) -> None:
        """Stand the character along another up axis or facing: the grid moves, Home frames."""
        if orientation == self._orientation:
            return
        self._orientation = orientation
        self._remove_grid()
        self._add_grid()
        self.reset_view()

    def _add_grid(self) -> None:
        if self._bounds is None:
            return
        grid = ground_grid(*self._bounds, self._orientation.up)
        self._grid_actor = self.plotter.add_mesh(
            grid,
            name="ground_grid",
            color=GRID_COLOR,  # opaque: a translucent pass costs a third of a frame here
            line_width=1,
            lighting=False,
            pickable=False,
            render=False,
            reset_camera=False,
        )
        self._grid_actor.SetVisibility(self._grid_visible)

    def _remove_grid(self) -> None:
        if self._grid_actor is not None:
            self.plotter.remove_actor(self._grid_actor, render=False)
            self._grid_actor = None

    @property
    def grid_visible(self) -> bool:
        return self._grid_visible

    def set_grid_visible(self, visible: bool) -> None:
        self._grid_visible = bool(visible)
        if self._grid_actor is not None:
            self._grid_actor.SetVisibility(self._grid_visible)
        self.render()

    @property
    def axes_visible(self) -> bool:
        return self._axes_visible

    def set_axes_visible(self, visible: bool) -> None:
        self._axes_visible = bool(visible)
        if visible:
            self.plotter.show_axes()
        else:
            self.plotter.hide_axes()
        self.render()

    # -- camera ----------------------------------------------------------------------------------
    def reset_view(self) -> None:
        """Home: the whole mesh from the character's front, a little above and to its left,
        its up pointing up, fitted to the viewport's current shape
        (:func:`geometry.camera.home_view`)."""
        cam = self.plotter.camera
        cam.view_angle = VIEW_ANGLE
        cam.parallel_projection = False
        if self._bounds is None:
            lower, upper = np.full(3, -1.0), np.full(3, 1.0)
        else:
            lower, upper = self._bounds
        w, h = max(1, self.plotter.width()), max(1, self.plotter.height())
        position, focal, up = home_view(lower, upper, self._orientation, aspect=w / h)
        cam.focal_point = focal
        cam.position = position
        cam.up = up
        self._renderer.ResetCameraClippingRange()
        self.render()
        self.camera_changed.emit()

    def camera_state(self) -> CameraState:
        """The current camera and viewport size (widget pixels)."""
        cam = self.plotter.camera
        w, h = self.plotter.width(), self.plotter.height()
        return CameraState(
            position=tuple(float(x) for x in cam.position),
            focal_point=tuple(float(x) for x in cam.focal_point),
            view_up=tuple(float(x) for x in cam.up),
            view_angle=float(cam.view_angle),
            width=max(1, int(w)),
            height=max(1, int(h)),
            parallel_projection=bool(cam.parallel_projection),
            parallel_scale=float(cam.parallel_scale),
        )

    def set_camera_state(self, state: CameraState) -> None:
        cam = self.plotter.camera
        cam.position = state.position
        cam.focal_point = state.focal_point
        cam.up = state.view_up
        cam.view_angle = state.view_angle
        cam.parallel_projection = state.parallel_projection
        cam.parallel_scale = state.parallel_scale
        self._renderer.ResetCameraClippingRange()
        self.render()
        self.camera_changed.emit()

    # -- modes -----------------------------------------------------------------------------------
    @property
    def sketch_mode(self) -> bool:
        return self._sketch

    def set_sketch_mode(self, sketch: bool) -> None:
        """Sketch: the overlay takes the mouse and the camera is locked.  Else: navigate."""
        self._sketch = bool(sketch)
        iren = self.plotter.iren.interactor
        iren.SetInteractorStyle(self._still_style if sketch else self._navigate_style)
        self.strokes.set_active(sketch)

    def _on_stroke_started(self) -> None:
        logger.debug("stroke started; camera locked")

    def _on_interaction_start(self, *_args: object) -> None:
        self._still_timer.stop()
        self._renderer.SetUseFXAA(False)

    def _on_interaction_end(self, *_args: object) -> None:
        self._still_timer.start()
        self.camera_changed.emit()

    # -- rendering -------------------------------------------------------------------------------
    def render(self) -> None:
        """Render a fast frame now; an anti-aliased one follows when the view stays still.

        Does nothing before the widget is first shown.
        """
        self._renderer.SetUseFXAA(False)
        self.plotter.render()
        self._still_timer.start()

    def render_still(self) -> None:
        """Render the anti-aliased still frame now (screenshots call this)."""
        self._still_timer.stop()
        self._renderer.SetUseFXAA(True)
        self.plotter.render()

    def screenshot(self, size: tuple[int, int] | None = None, *,
                   strokes: bool = False) -> np.ndarray:
        """The 3D image, ``(h, w, 3) uint8`` (the anti-aliased still frame).

        Parameters
        ----------
        size : (w, h), optional
            Render at this size instead of the view's (the camera's vertical angle is kept, so a
            wider picture shows more at the sides); the view is drawn again at its own size after.
        strokes : bool
            Paint the stroke overlay (the last stroke, the sketch guides) over the picture,
            scaled with it.
        """
        self._still_timer.stop()
        self._renderer.SetUseFXAA(True)
        with self.plotter.window_size_context(size):
            self.plotter.render()
            img = np.asarray(self.plotter.screenshot(return_img=True))
        if size is not None:
            self.plotter.render()
        return self._paint_strokes(img) if strokes else img

    def _paint_strokes(self, img: np.ndarray) -> np.ndarray:
        h, w = img.shape[:2]
        pic = QImage(np.ascontiguousarray(img).data, w, h, 3 * w,
                     QImage.Format.Format_RGB888).copy()
        ow, oh = max(1, self.strokes.width()), max(1, self.strokes.height())
        scale = h / oh  # the vertical view angle maps the overlay's height onto the picture's
        painter = QPainter(pic)
        painter.translate((w - ow * scale) / 2.0, 0.0)
        painter.scale(scale, scale)
        self.strokes.render(painter, QPoint(), QRegion(), QWidget.RenderFlag.DrawChildren)
        painter.end()
        pic = pic.convertToFormat(QImage.Format.Format_RGB888)
        buf = np.frombuffer(pic.constBits(), np.uint8, count=pic.bytesPerLine() * h)
        return buf.reshape(h, pic.bytesPerLine())[:, : 3 * w].reshape(h, w, 3).copy()

    def close_plotter(self) -> None:
        """Release the render window (call once, when the window closes)."""
        self._still_timer.stop()
        self.strokes.set_active(False)
        self.plotter.close()
