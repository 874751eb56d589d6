"""Stroke capture: a transparent overlay that records a left-button drag as a 2D stroke.

The overlay is a plain QWidget laid over the viewport (a ``QOpenGLWidget``, so Qt composites the
overlay above the 3D image without re-rendering the scene).  While active it takes every mouse
event, so the camera cannot move under a stroke; while inactive it is transparent to the mouse and
the viewport navigates as usual.  It only emits intents: what a stroke does is decided elsewhere.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import (
    QColor,
    QKeyEvent,
    QMouseEvent,
    QPainter,
    QPaintEvent,
    QPen,
    QWheelEvent,
)
from PySide6.QtWidgets import QWidget

from geometry.camera import CameraState
from geometry.polyline import polyline_length
from widgets.sketch_overlay import screen_polygon

logger = logging.getLogger(__name__)

#: Stroke pen: wide enough to see on a busy mesh, narrow enough to draw a limb precisely.
STROKE_WIDTH = 3.0
STROKE_COLOR = QColor(255, 136, 0)
#: A press and release that moved the pointer less than this (pixels) is a click, not a stroke.
MIN_STROKE_LENGTH = 4.0


class StrokeCapture(QWidget):
    """Overlay that turns a left-button drag into ``stroke_finished(points, camera)``.

    Parameters
    ----------
    camera_provider : callable
        Returns the :class:`geometry.camera.CameraState` of the viewport underneath; called when a
        stroke starts, so the camera travels with the points it explains.
    parent : QWidget
        The viewport widget the overlay covers (its pixels are the stroke's pixels).

    Signals
    -------
    stroke_started()
        The left button went down in sketch mode (:meth:`press_modifiers` has the keys held).
    stroke_finished(points, camera)
        ``points`` ``(k, 2) float64`` widget pixels (top-left origin, y down), ``k >= 2``;
        ``camera`` the :class:`CameraState` at the stroke's start.
    stroke_cancelled()
        Esc during a stroke, or sketch mode left while drawing.
    stroke_moved(points)
        The stroke being drawn grew: all its points so far, ``(k, 2) float64``.
    hover_moved(x, y)
        The pointer moved with no button down (only with mouse tracking on).
    stroke_clicked(x, y)
        The left button went up too close to where it went down to be a stroke.
    """

    stroke_started = Signal()
    stroke_finished = Signal(object, object)
    stroke_cancelled = Signal()
    stroke_moved = Signal(object)
    hover_moved = Signal(float, float)
    stroke_clicked = Signal(float, float)

    def __init__(self, camera_provider: Callable[[], CameraState], parent: QWidget) -> None:
        super().__init__(parent)
        self._camera_provider = camera_provider
        self._points: list[tuple[float, float]] = []
        self._drawing = False
        self._camera: CameraState | None = None
        self._modifiers = Qt.KeyboardModifier.NoModifier
        #: the last finished stroke stays on screen until the next one starts (or clear())
        self._shown: np.ndarray | None = None
        self.setAttribute(Qt.WidgetAttribute.WA_NoSystemBackground)
        self.setAttribute(Qt.WidgetAttribute.WA_TranslucentBackground)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setMouseTracking(False)
        self._active = True
        self.set_active(False)

    # -- state ---------------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        return self._active

    @property
    def drawing(self) -> bool:
        return self._drawing

    def set_active(self, active: bool) -> None:
        """Capture strokes (sketch mode) or let the mouse through to the viewport (navigate)."""
        if active == self._active:
            return
        self._active = active
        if not active:
            self.cancel()
            self.clear()
        self.setAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents, not active)
        self.setCursor(Qt.CursorShape.CrossCursor if active else Qt.CursorShape.ArrowCursor)
        if active:
            self.setFocus(Qt.FocusReason.OtherFocusReason)

    def press_modifiers(self) -> Qt.KeyboardModifier:
        """The keyboard modifiers held when the stroke being drawn (or the last) started."""
        return self._modifiers

    def current_points(self) -> np.ndarray:
        """The stroke being drawn, ``(k, 2) float64`` (empty when not drawing)."""
        return np.array(self._points, dtype=np.float64).reshape(-1, 2)

    def shown_points(self) -> np.ndarray | None:
        """The stroke on screen (being drawn, or the last finished one), or None."""
        if self._drawing:
            return self.current_points()
        return self._shown

    def cancel(self) -> None:
        """Abandon the stroke being drawn (emits ``stroke_cancelled`` if there was one)."""
        if not self._drawing:
            return
        self._drawing = False
        self._points = []
        self._camera = None
        self.update()
        logger.debug("stroke cancelled")
        self.stroke_cancelled.emit()

    def clear(self) -> None:
        """Remove the last finished stroke from the screen."""
        if self._shown is not None:
            self._shown = None
            self.update()

    # -- events --------------------------------------------------------------------------------
    def mousePressEvent(self, event: QMouseEvent) -> None:
        if not self._active:
            event.ignore()
            return
        if event.button() != Qt.MouseButton.LeftButton or self._drawing:
            event.accept()  # other buttons do nothing in sketch mode: the camera stays put
            return
        self.setFocus(Qt.FocusReason.MouseFocusReason)
        p = event.position()
        self._points = [(p.x(), p.y())]
        self._camera = self._camera_provider()
        self._modifiers = event.modifiers()
        self._drawing = True
        self._shown = None
        self.update()
        self.stroke_started.emit()
        event.accept()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if self._drawing:
            p = event.position()
            if (p.x(), p.y()) != self._points[-1]:
                self._points.append((p.x(), p.y()))
                self.update()
                self.stroke_moved.emit(self.current_points())
        elif self._active:
            p = event.position()
            self.hover_moved.emit(p.x(), p.y())
        event.accept()

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        event.accept()
        if event.button() != Qt.MouseButton.LeftButton or not self._drawing:
            return
        p = event.position()
        if (p.x(), p.y()) != self._points[-1]:
            self._points.append((p.x(), p.y()))
        points = self.current_points()
        camera = self._camera
        self._drawing = False
        self._points = []
        self._camera = None
        length = polyline_length(points)
        if len(points) < 2 or length < MIN_STROKE_LENGTH or camera is None:
            logger.debug("click without drag (%.1f px): not a stroke", length)
            self.update()
            self.stroke_clicked.emit(p.x(), p.y())
            return
        self._shown = points
        self.update()
        logger.debug("stroke of %d points, %.0f px", len(points), length)
        self.stroke_finished.emit(points, camera)

    def wheelEvent(self, event: QWheelEvent) -> None:
        event.accept()  # no zoom under the pen

    def keyPressEvent(self, event: QKeyEvent) -> None:
        if event.key() == Qt.Key.Key_Escape and (self._drawing or self._shown is not None):
            self.cancel()
            self.clear()
            event.accept()
            return
        super().keyPressEvent(event)

    def paintEvent(self, event: QPaintEvent) -> None:
        pts = self.shown_points()
        if pts is None or len(pts) < 2:
            return
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        pen = self.stroke_pen()
        pen.setCapStyle(Qt.PenCapStyle.RoundCap)
        pen.setJoinStyle(Qt.PenJoinStyle.RoundJoin)
        painter.setPen(pen)
        self.draw_stroke(painter, pts)
        painter.end()

    def stroke_pen(self) -> QPen:
        """The pen the shown stroke is drawn with (round caps and joins are added)."""
        return QPen(STROKE_COLOR, STROKE_WIDTH)

    def draw_stroke(self, painter: QPainter, pts: np.ndarray) -> None:
        """Draw the shown stroke's ``(k, 2)`` pixel points with the painter's pen."""
        painter.drawPolyline(screen_polygon(pts))
