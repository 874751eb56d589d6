"""Guides of sketch posing drawn over the viewport: the limb under the cursor, the predicted limb,
its end point and the limb's shadow on the ground; and a small navigation pop-up.

:class:`SketchGuides` is a transparent, mouse-transparent widget laid over a
:class:`widgets.stroke_capture.StrokeCapture` (it follows the overlay's size).  It paints screen
polylines with QPainter, so a preview frame costs a repaint of the overlay only, never a 3D
render.  Everything is given in widget pixels; what to show is decided by the sketch controller.

References
----------
Chen, Wu, Lin, Su (2009), section III-B and Fig. 2 (limb highlight, predicted curve, shadow,
navigation pop-up).
"""

from __future__ import annotations

import logging

import numpy as np
from PySide6.QtCore import QEvent, QObject, QPointF, QRect, Qt, Signal
from PySide6.QtGui import QColor, QPainter, QPaintEvent, QPen, QPolygonF
from PySide6.QtWidgets import QFrame, QGridLayout, QToolButton, QWidget

logger = logging.getLogger(__name__)

#: the limb under the cursor (yellow: apart from the rig view's cyan joints and the clay skin)
HIGHLIGHT_COLOR = QColor(255, 230, 0)
#: the predicted final limb and its end point
PREDICTED_COLOR = QColor(60, 230, 90)
#: the limb's shadow on the ground plane
SHADOW_COLOR = QColor(190, 80, 255)
SNAP_COLOR = QColor(255, 255, 255)
LINE_WIDTH = 3.0
MARKER_RADIUS = 5.0

GUIDES = ("highlight", "predicted", "shadow")


class GeometryFollower(QObject):
    """Keeps an overlay widget on top of another one: same geometry, on every resize or move.

    Parameters
    ----------
    widget : QWidget
        The overlay that follows (it owns the follower).
    target : QWidget
        The widget it covers.
    """

    def __init__(self, widget: QWidget, target: QWidget) -> None:
        super().__init__(widget)
        self.widget, self.target = widget, target
        widget.setGeometry(target.geometry())
        target.installEventFilter(self)

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is self.target and event.type() in (QEvent.Type.Resize, QEvent.Type.Move):
            self.widget.setGeometry(self.target.geometry())
        return False


def passive_overlay(widget: QWidget, under: QWidget) -> GeometryFollower:
    """Make ``widget`` a see-through overlay that takes no mouse or focus and covers ``under``.

    Returns the follower that keeps it over ``under`` (keep a reference).
    """
    widget.setAttribute(Qt.WidgetAttribute.WA_TransparentForMouseEvents)
    widget.setAttribute(Qt.WidgetAttribute.WA_NoSystemBackground)
    widget.setAttribute(Qt.WidgetAttribute.WA_TranslucentBackground)
    widget.setFocusPolicy(Qt.FocusPolicy.NoFocus)
    return GeometryFollower(widget, under)


def screen_polygon(points: np.ndarray) -> QPolygonF:
    """``(k, 2)`` pixel points as a Qt polygon (for ``drawPolyline`` / ``drawPolygon``)."""
    return QPolygonF([QPointF(float(x), float(y)) for x, y in points])


class SketchGuides(QWidget):
    """Screen-space guides of the sketch stage, just under a stroke-capture overlay.

    Parameters
    ----------
    under : QWidget
        The :class:`StrokeCapture` (or any overlay): the guides become its sibling stacked right
        under it (so the stroke being drawn stays on top of the prediction) and follow its
        geometry.
    """

    def __init__(self, under: QWidget) -> None:
        super().__init__(under.parentWidget())
        self._lines: dict[str, np.ndarray | None] = dict.fromkeys(GUIDES)
        self._snap: np.ndarray | None = None
        self._end: np.ndarray | None = None
        self._follower = passive_overlay(self, under)
        self.stackUnder(under)
        self.show()

    # -- state -----------------------------------------------------------------------------------
    def line(self, name: str) -> np.ndarray | None:
        """The ``(k, 2)`` pixels of a guide (``"highlight"``, ``"predicted"``, ``"shadow"``)."""
        return self._lines[name]

    @property
    def snap_point(self) -> np.ndarray | None:
        return self._snap

    @property
    def end_point(self) -> np.ndarray | None:
        return self._end

    def _dirty(self, *shapes: np.ndarray | None) -> None:
        """Repaint only around these polylines/points (old and new): on software GL every
        repainted pixel of an overlay is composited again over the 3D view."""
        pts = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in shapes if p is not None]
        pts = [p for p in pts if len(p)]
        if not pts:
            return
        allp = np.vstack(pts)
        margin = MARKER_RADIUS + LINE_WIDTH + 2.0
        lo = np.floor(allp.min(axis=0) - margin)
        hi = np.ceil(allp.max(axis=0) + margin)
        self.update(QRect(int(lo[0]), int(lo[1]), int(hi[0] - lo[0]), int(hi[1] - lo[1])))

    def set_line(self, name: str, points: np.ndarray | None) -> None:
        """Show (or with None hide) a guide polyline, ``(k, 2)`` pixels."""
        if name not in self._lines:
            raise ValueError(f"unknown guide {name!r}; one of {GUIDES}")
        pts = None if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts is not None:
            pts = pts[np.all(np.isfinite(pts), axis=1)]
        old = self._lines[name]
        self._lines[name] = pts if pts is not None and len(pts) >= 2 else None
        self._dirty(old, self._lines[name])

    def set_markers(self, *, snap: np.ndarray | None = None, end: np.ndarray | None = None) -> None:
        """The snapped cursor point on the highlighted limb and the predicted end point."""
        old = (self._snap, self._end)
        self._snap = None if snap is None else np.asarray(snap, dtype=np.float64).reshape(2)
        self._end = None if end is None else np.asarray(end, dtype=np.float64).reshape(2)
        self._dirty(*old, self._snap, self._end)

    def clear(self, *names: str) -> None:
        """Hide the named guides (all of them, markers included, when none is named)."""
        old = [self._lines[n] for n in names or GUIDES]
        for name in names or GUIDES:
            self._lines[name] = None
        if not names:
            old += [self._snap, self._end]
            self._snap = self._end = None
        self._dirty(*old)

    # -- painting --------------------------------------------------------------------------------
    def paintEvent(self, event: QPaintEvent) -> None:
        empty = all(v is None for v in self._lines.values())
        if empty and self._snap is None and self._end is None:
            return
        painter = QPainter(self)
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        styles = {
            "shadow": (SHADOW_COLOR, Qt.PenStyle.DashLine),
            "highlight": (HIGHLIGHT_COLOR, Qt.PenStyle.SolidLine),
            # dashed: the stroke underneath shows through where the prediction follows it
            "predicted": (PREDICTED_COLOR, Qt.PenStyle.DashLine),
        }
        for name in ("shadow", "highlight", "predicted"):
            pts = self._lines[name]
            if pts is None:
                continue
            color, style = styles[name]
            pen = QPen(color, LINE_WIDTH, style)
            pen.setCapStyle(Qt.PenCapStyle.RoundCap)
            pen.setJoinStyle(Qt.PenJoinStyle.RoundJoin)
            painter.setPen(pen)
            painter.drawPolyline(screen_polygon(pts))
        for point, color in ((self._end, PREDICTED_COLOR), (self._snap, SNAP_COLOR)):
            if point is None:
                continue
            painter.setPen(QPen(QColor(0, 0, 0), 1.5))
            painter.setBrush(color)
            painter.drawEllipse(QPointF(*point), MARKER_RADIUS, MARKER_RADIUS)
        painter.end()


class NavigationPopup(QFrame):
    """A small pad of rotate and zoom buttons (the paper's Fig. 2a), for sketch mode.

    Signals
    -------
    rotate_requested(azimuth, elevation)
        Degrees to orbit the camera about the focal point.
    zoom_requested(factor)
        Above 1 zooms in.
    """

    rotate_requested = Signal(float, float)
    zoom_requested = Signal(float)

    #: degrees per click and zoom factor per click
    STEP_DEG = 15.0
    ZOOM = 1.2

    def __init__(self, parent: QWidget) -> None:
        super().__init__(parent)
        self.setObjectName("SketchNavigationPopup")
        self.setFrameShape(QFrame.Shape.StyledPanel)
        self.setAutoFillBackground(True)
        grid = QGridLayout(self)
        grid.setContentsMargins(3, 3, 3, 3)
        grid.setSpacing(1)
        self.buttons: dict[str, QToolButton] = {}
        specs = [
            ("up", "▲", 0, 1, "Orbit up", lambda: self.rotate_requested.emit(0.0, self.STEP_DEG)),
            ("left", "◀", 1, 0, "Orbit left",
             lambda: self.rotate_requested.emit(-self.STEP_DEG, 0.0)),
            ("right", "▶", 1, 2, "Orbit right",
             lambda: self.rotate_requested.emit(self.STEP_DEG, 0.0)),
            ("down", "▼", 2, 1, "Orbit down",
             lambda: self.rotate_requested.emit(0.0, -self.STEP_DEG)),
            ("zoom_in", "+", 0, 3, "Zoom in", lambda: self.zoom_requested.emit(self.ZOOM)),
            ("zoom_out", "−", 2, 3, "Zoom out", lambda: self.zoom_requested.emit(1 / self.ZOOM)),
        ]
        for name, text, row, col, tip, slot in specs:
            b = QToolButton(self)
            b.setText(text)
            b.setToolTip(tip)
            b.setAutoRepeat(True)
            b.setFixedSize(22, 22)
            b.clicked.connect(slot)
            grid.addWidget(b, row, col)
            self.buttons[name] = b
        self.adjustSize()
