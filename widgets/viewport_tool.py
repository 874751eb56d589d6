"""What the viewport's manipulators share: a layer drawn on top, screen-sized geometry, and the
mouse and keys of a drag.

- :class:`ToolLayer` is a renderer of its own on a layer above the viewport's scene and the
  skeleton's X-ray layer (:class:`widgets.skeleton_view.SkeletonView`), sharing the viewport's
  camera and clearing depth, so a gizmo is never hidden inside the mesh.  Before each frame it
  calls back, so that handles keep a constant size in pixels and face the camera while the view
  orbits or zooms.  A tool's own changes ask for a frame once control returns to the event
  loop, and none when something else drew one meanwhile: a controller that answers a drag's
  live signal by updating the tools first and then the mesh (which renders) draws one frame per
  mouse move.
- :class:`DragTool` watches the viewport's render widget (an event filter, as
  :class:`app.controllers.rig_controller.RigController` does for node drags): a left press on one
  of its handles starts a drag and takes the mouse from the camera; a press anywhere else goes on
  to the camera as before.  The pointer over a handle highlights it.  While dragging, Ctrl
  snaps, Esc or a right click cancels (the application's Esc shortcuts do not fire then).

Tools only draw and emit; what a drag changes is decided by a controller (one undo command per
drag: a drag emits ``drag_started``, then live updates, then exactly one of its final signal or
``cancelled``; a press and release without motion is cancelled too).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import pyvista as pv
from PySide6.QtCore import QCoreApplication, QEvent, QObject, QPointF, Qt, QTimer, Signal
from PySide6.QtGui import QKeyEvent, QMouseEvent
from vtkmodules.vtkRenderingCore import vtkRenderer

from geometry.camera import CameraState
from geometry.types import FloatArray
from widgets.viewport import Viewport

logger = logging.getLogger(__name__)

#: the render window layer of the tools: above the scene (0) and the skeleton's X-ray layer (1)
TOOL_LAYER = 2
#: Blender's axis colours (its default theme): X red, Y green, Z blue; view-aligned handles white
AXIS_COLORS: tuple[tuple[float, float, float], ...] = (
    (1.0, 0.2, 0.32),
    (0.545, 0.863, 0.0),
    (0.157, 0.565, 1.0),
)
VIEW_COLOR = (0.92, 0.92, 0.92)
#: a hovered or dragged handle is its colour brightened this far towards white
HIGHLIGHT_MIX = 0.55
LINE_WIDTH = 3.0
HIGHLIGHT_WIDTH = 5.0
#: handles are picked within this many pixels
PICK_RADIUS = 8.0

#: a tool's handle: a name (``"x"``, ``"view"``, ``"plane"``, ...) or a joint index
Handle = str | int


def highlighted(color: tuple[float, float, float]) -> tuple[float, float, float]:
    """A handle's colour while hovered or dragged."""
    r, g, b = (c + (1.0 - c) * HIGHLIGHT_MIX for c in color)
    return (r, g, b)


def world_per_pixel(camera: CameraState, points: FloatArray) -> FloatArray:
    """How many world units one pixel spans at each point's depth.

    Parameters
    ----------
    camera : CameraState
    points : (k, 3) float64

    Returns
    -------
    (k,) float64
        Positive; points at or behind the eye of a perspective camera get the value of a point
        just in front of it.
    """
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if camera.parallel_projection:
        return np.full(len(p), 2.0 * camera.parallel_scale / camera.height)
    _, _, forward = camera.frame()
    depth = (p - np.asarray(camera.position)) @ forward
    depth = np.maximum(depth, 1e-6 * max(float(np.max(np.abs(depth))), 1e-9))
    return 2.0 * depth * np.tan(np.radians(camera.view_angle) / 2.0) / camera.height


def towards_eye(camera: CameraState, point: FloatArray) -> FloatArray:
    """The unit vector from ``point`` to the eye (against the view direction when parallel)."""
    _, _, forward = camera.frame()
    if camera.parallel_projection:
        return -forward
    v = np.asarray(camera.position, dtype=np.float64) - np.asarray(point, dtype=np.float64)
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else -forward


def screen_circle(camera: CameraState, centre: FloatArray, radius_px: float,
                  n_points: int) -> FloatArray:
    """A circle facing the eye around ``centre``, ``radius_px`` pixels wide on screen.

    Returns
    -------
    (n_points, 3) float64
        World points from the circle's rightmost point on screen, counter-clockwise, the last
        one the first again.
    """
    c = np.asarray(centre, dtype=np.float64)
    v = towards_eye(camera, c)
    right, _, _ = camera.frame()
    u = right - (right @ v) * v
    u /= np.linalg.norm(u)
    w = np.cross(v, u)
    r = radius_px * float(world_per_pixel(camera, c[None])[0])
    t = np.linspace(0.0, 2.0 * np.pi, n_points)
    return c + r * (np.outer(np.cos(t), u) + np.outer(np.sin(t), w))


def line_poly(n_points: int, *, closed: bool = False) -> pv.PolyData:
    """A polyline of ``n_points`` points (all at the origin until moved), closed if asked."""
    ids = [*range(n_points), 0] if closed else list(range(n_points))
    return pv.PolyData(np.zeros((n_points, 3), dtype=np.float32),
                       lines=np.asarray([len(ids), *ids], dtype=np.int64))


def set_points(actor: pv.Actor, points: FloatArray) -> None:
    """Move an actor's points in place (same count)."""
    poly = actor.mapper.dataset
    poly.points[:] = np.asarray(points, dtype=np.float32)
    poly.GetPoints().Modified()


def flat_actor(poly: pv.PolyData, color: tuple[float, float, float], *,
               line_width: float = LINE_WIDTH, opacity: float = 1.0,
               lit: bool = False) -> pv.Actor:
    """An unpickable actor in one colour, unlit unless asked (gizmo handles read as flat)."""
    mapper = pv.DataSetMapper(poly)
    mapper.ScalarVisibilityOff()
    actor = pv.Actor(mapper=mapper)
    prop = actor.prop
    prop.color = color
    prop.line_width = line_width
    prop.opacity = opacity
    prop.lighting = lit
    actor.SetPickable(False)
    return actor


class ToolLayer:
    """A renderer above the viewport's scene for one tool's actors.

    Parameters
    ----------
    viewport : Viewport
        The view drawn into; its camera is shared.
    before_render : callable
        Called with the viewport's camera before each frame while the layer is shown (to size
        and turn the handles); the actors may be moved in place there.
    """

    def __init__(self, viewport: Viewport,
                 before_render: Callable[[CameraState], None]) -> None:
        self.viewport = viewport
        self._before_render = before_render
        plotter = viewport.plotter
        self.renderer = vtkRenderer()
        self.renderer.SetLayer(TOOL_LAYER)
        self.renderer.InteractiveOff()
        self.renderer.SetActiveCamera(plotter.renderer.GetActiveCamera())
        ren_win = plotter.ren_win
        ren_win.SetNumberOfLayers(max(TOOL_LAYER + 1, ren_win.GetNumberOfLayers()))
        ren_win.AddRenderer(self.renderer)
        self.renderer.AddObserver("StartEvent", self._on_start)
        self._shown = False
        self._stale = False  # changed since the last frame
        self.renderer.DrawOff()

    @property
    def shown(self) -> bool:
        return self._shown

    def set_shown(self, shown: bool) -> None:
        if bool(shown) != self._shown:
            self._shown = bool(shown)
            self.renderer.SetDraw(self._shown)
            self.request_render()

    def request_render(self) -> None:
        """Draw a frame when the event loop next runs, unless one is drawn before."""
        if not self._stale:
            self._stale = True
            QTimer.singleShot(0, self.viewport, self._flush)

    def _flush(self) -> None:
        if self._stale:
            self._stale = False  # a hidden layer's renderer sees no frame start
            self.viewport.render()

    def add(self, actor: pv.Actor) -> pv.Actor:
        self.renderer.AddActor(actor)
        return actor

    def _on_start(self, *_args: object) -> None:
        self._stale = False
        if not self._shown:
            return
        try:
            camera = self.viewport.camera_state()
        except ValueError:  # a degenerate camera for a moment (up along the view): keep as is
            return
        self._before_render(camera)

    def close(self) -> None:
        """Remove the actors and the renderer (nothing left to remove after the plotter closed)."""
        self.renderer.RemoveAllViewProps()
        ren_win = getattr(self.viewport.plotter, "ren_win", None)
        if ren_win is not None:
            ren_win.RemoveRenderer(self.renderer)


class _KeyWatch(QObject):
    """Application-wide key filter, installed only while a drag runs: Esc cancels the drag
    (before any shortcut sees it), Ctrl turns snapping on and off."""

    def __init__(self, tool: DragTool) -> None:
        super().__init__(tool)
        self.tool = tool

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        kind = event.type()
        if kind not in (QEvent.Type.KeyPress, QEvent.Type.KeyRelease,
                        QEvent.Type.ShortcutOverride):
            return False
        assert isinstance(event, QKeyEvent)
        key = event.key()
        if key == Qt.Key.Key_Escape:
            if kind == QEvent.Type.ShortcutOverride:
                event.accept()  # delivered as a key press to us, not as a shortcut
            elif kind == QEvent.Type.KeyPress:
                self.tool.cancel()
            return True
        if key == Qt.Key.Key_Control and kind != QEvent.Type.ShortcutOverride:
            self.tool._set_snap(kind == QEvent.Type.KeyPress)
            return False
        return False


class DragTool(QObject):
    """Base of the viewport's manipulators: hover, press on a handle, drag, release, cancel.

    Subclasses draw their handles on :attr:`layer` and implement :meth:`_hit` (the handle under
    a pixel), :meth:`_begin`, :meth:`_drag_to` and :meth:`_finish`; this class routes the mouse
    and the keys.

    Parameters
    ----------
    viewport : Viewport
        The view whose render widget (``viewport.plotter``) the tool watches.

    Signals
    -------
    drag_started(handle)
        A drag began on ``handle`` (:data:`Handle`: the tool's handle name, or a joint index).
    cancelled()
        The drag ended without an edit: Esc, a right click, the tool hidden, or a press and
        release without motion.
    """

    drag_started = Signal(object)
    cancelled = Signal()

    def __init__(self, viewport: Viewport) -> None:
        super().__init__(viewport)
        self.viewport = viewport
        self.layer = ToolLayer(viewport, self._update)
        self._hover: Handle | None = None
        self._active: Handle | None = None  # the dragged handle
        self._moved = False
        self._snap = False
        self._last: tuple[float, float] | None = None
        self._keys = _KeyWatch(self)
        viewport.plotter.installEventFilter(self)

    # -- state -----------------------------------------------------------------------------------
    @property
    def visible(self) -> bool:
        return self.layer.shown

    @property
    def hovered(self) -> Handle | None:
        """The handle under the pointer (None: none)."""
        return self._hover

    @property
    def dragging(self) -> Handle | None:
        """The handle being dragged (None: no drag)."""
        return self._active

    @property
    def snapping(self) -> bool:
        return self._snap

    def set_visible(self, visible: bool) -> None:
        """Show the tool and let it take presses on its handles, or hide it (a drag cancels)."""
        visible = bool(visible)
        if not visible:
            self.cancel()
            self._hover = None
        if visible != self.layer.shown:
            self.layer.set_shown(visible)
            self._restyle()
            self.layer.request_render()

    def cancel(self) -> None:
        """Abandon the drag (emits ``cancelled`` if one runs)."""
        if self._active is None:
            return
        self._end_drag()
        logger.debug("%s drag cancelled", type(self).__name__)
        self.cancelled.emit()

    def close(self) -> None:
        """Stop watching the viewport and remove the actors."""
        self.cancel()
        self.viewport.plotter.removeEventFilter(self)
        self.layer.close()

    # -- for subclasses ----------------------------------------------------------------------------
    def _hit(self, pixel: FloatArray, camera: CameraState) -> Handle | None:
        """The handle under ``pixel`` (widget pixels), or None."""
        raise NotImplementedError

    def _begin(self, handle: Handle, pixel: FloatArray, camera: CameraState) -> None:
        """Remember what a drag of ``handle`` needs; called before ``drag_started``."""
        raise NotImplementedError

    def _drag_to(self, pixel: FloatArray, snap: bool) -> None:
        """The pointer is at ``pixel``: keep the result and emit the live update."""
        raise NotImplementedError

    def _finish(self) -> None:
        """The drag ended with an edit (the tool is no longer dragging): emit the final signal
        with the result of the last :meth:`_drag_to`."""
        raise NotImplementedError

    def _update(self, camera: CameraState) -> None:
        """Place the actors for this frame (called before each render while shown)."""
        raise NotImplementedError

    def _restyle(self) -> None:
        """Colours and widths for the hovered and dragged handles."""

    def _start(self, handle: Handle, pixel: FloatArray) -> None:
        """Begin a drag of ``handle`` with the pointer at ``pixel``."""
        self.cancel()
        self._begin(handle, np.asarray(pixel, dtype=np.float64), self.viewport.camera_state())
        self._active = handle
        self._hover = handle
        self._moved = False
        self._last = (float(pixel[0]), float(pixel[1]))
        app = QCoreApplication.instance()
        if app is not None:
            app.installEventFilter(self._keys)
        self._restyle()
        self.layer.request_render()
        logger.debug("%s drag of %s started", type(self).__name__, handle)
        self.drag_started.emit(handle)

    def _end_drag(self) -> None:
        self._active = None
        self._last = None
        app = QCoreApplication.instance()
        if app is not None:
            app.removeEventFilter(self._keys)
        self._restyle()
        self.layer.request_render()

    def _set_snap(self, snap: bool) -> None:
        if snap == self._snap:
            return
        self._snap = snap
        if self._active is not None and self._last is not None and self._moved:
            self.layer.request_render()  # first: a handler that renders makes it moot
            self._drag_to(np.asarray(self._last), snap)

    # -- events ----------------------------------------------------------------------------------
    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is not self.viewport.plotter:
            return False
        kind = event.type()
        if kind in (QEvent.Type.MouseButtonPress, QEvent.Type.MouseButtonDblClick):
            assert isinstance(event, QMouseEvent)
            return self._press(event)
        if kind == QEvent.Type.MouseMove:
            assert isinstance(event, QMouseEvent)
            return self._move(event)
        if kind == QEvent.Type.MouseButtonRelease:
            assert isinstance(event, QMouseEvent)
            return self._release(event)
        if kind == QEvent.Type.Leave and self._active is None and self._hover is not None:
            self._hover = None
            self._restyle()
            self.layer.request_render()
        return False

    @staticmethod
    def _pixel(pos: QPointF) -> FloatArray:
        return np.array([pos.x(), pos.y()], dtype=np.float64)

    def _press(self, event: QMouseEvent) -> bool:
        if self._active is not None:
            if event.button() == Qt.MouseButton.RightButton:
                self.cancel()
            return True
        if (event.button() != Qt.MouseButton.LeftButton or not self.layer.shown
                or self.viewport.sketch_mode):
            return False
        pixel = self._pixel(event.position())
        handle = self._hit(pixel, self.viewport.camera_state())
        if handle is None:
            return False
        self._snap = bool(event.modifiers() & Qt.KeyboardModifier.ControlModifier)
        self._start(handle, pixel)
        return True

    def _move(self, event: QMouseEvent) -> bool:
        pixel = self._pixel(event.position())
        if self._active is not None:
            if not event.buttons() & Qt.MouseButton.LeftButton:
                self.cancel()  # the release went elsewhere: no drag may outlive its button
                return False
            self._snap = bool(event.modifiers() & Qt.KeyboardModifier.ControlModifier)
            if (float(pixel[0]), float(pixel[1])) != self._last:
                self._moved = True
                self._last = (float(pixel[0]), float(pixel[1]))
                self.layer.request_render()
                self._drag_to(pixel, self._snap)
            return True
        if (self.layer.shown and not self.viewport.sketch_mode
                and event.buttons() == Qt.MouseButton.NoButton):
            hover = self._hit(pixel, self.viewport.camera_state())
            if hover != self._hover:
                self._hover = hover
                self._restyle()
                self.layer.request_render()
        return False

    def _release(self, event: QMouseEvent) -> bool:
        if self._active is None:
            return False
        if event.button() != Qt.MouseButton.LeftButton:
            return True
        pixel = self._pixel(event.position())
        snap = bool(event.modifiers() & Qt.KeyboardModifier.ControlModifier)
        moved = (float(pixel[0]), float(pixel[1])) != self._last
        if not (self._moved or moved):
            self.cancel()  # a click on a handle: no edit
            return True
        if moved or snap != self._snap:
            self._snap = snap
            self._drag_to(pixel, snap)
        self._end_drag()
        self._finish()
        return True
