"""The graph editor: animation curves (:class:`geometry.fcurve.FCurve`) with their keys and
Bézier handles, edited by mouse and keyboard as in Blender's Graph Editor.

A view with intents: it shows the curves it is given (:meth:`GraphEditor.set_curves`, channel
name -> curve) and emits the curves a gesture makes, never changing a document itself.

- ``previewed(dict)``: channel -> new curve, on every mouse move of a drag (for a live view);
- ``edited(dict)``: channel -> new curve for the channels a finished gesture changed, once per
  drag or command (one undo step).

Mouse: left click selects a key (Shift adds or removes), a drag on a key moves the selected keys
in time and value (time snapped to whole frames while :attr:`GraphEditor.snap` is on), a drag on
a handle moves it, a drag on empty space box-selects; the wheel zooms about the cursor (Ctrl:
time only, Shift: value only); the middle button pans.  Keys: Home or F frames all keys, numpad
``.`` frames the selected ones, V sets the selected keys' handle type and T their interpolation
(menus, as Blender's), A selects all, Alt+A none, X or Delete deletes the selected keys.
Handles are shown where a segment beside the key is Bézier.

Built on ``QGraphicsView`` rather than pyqtgraph: the environment the lock file pins has no
pyqtgraph and ``./dev.sh lock`` cannot resolve new packages here, and the editor needs only a
flipped-y scene (frame, -value) with cosmetic pens, markers that keep their pixel size
(``ItemIgnoresTransformations``) and ``fitInView`` for framing, all of which Qt has.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QPoint, QPointF, QRect, QRectF, QSize, Qt, Signal
from PySide6.QtGui import (
    QAction,
    QBrush,
    QColor,
    QCursor,
    QKeyEvent,
    QMouseEvent,
    QPainter,
    QPainterPath,
    QPen,
    QWheelEvent,
)
from PySide6.QtWidgets import (
    QGraphicsEllipseItem,
    QGraphicsItem,
    QGraphicsLineItem,
    QGraphicsPathItem,
    QGraphicsRectItem,
    QGraphicsScene,
    QGraphicsView,
    QMenu,
    QRubberBand,
    QWidget,
)

from geometry.fcurve import BEZIER, HANDLE_TYPES, INTERPOLATIONS, FCurve

logger = logging.getLogger(__name__)

#: A press within this many pixels of a key or handle picks it.
PICK_RADIUS = 7.0
#: A press that moves less than this (pixels) is a click, not a drag.
DRAG_THRESHOLD = 3.0
#: Screen margin (pixels) left around framed keys.
FRAME_MARGIN = 30
PALETTE = (QColor(230, 90, 80), QColor(110, 200, 90), QColor(90, 140, 240), QColor(230, 180, 60),
           QColor(200, 110, 220), QColor(80, 200, 200))
SELECTED = QColor(255, 255, 255)
KEY_COLOR = QColor(20, 20, 20)
HANDLE_COLOR = QColor(170, 170, 170)
CURRENT_COLOR = QColor(90, 160, 255)
_SAMPLES_PER_SEGMENT = 48


@dataclass(frozen=True)
class Pick:
    """What a press hit: a key, or one of its handles (``side`` ``"left"``/``"right"``)."""

    channel: str
    index: int
    side: str | None = None


def _pen(color: QColor, width: float = 1.5) -> QPen:
    pen = QPen(color, width)
    pen.setCosmetic(True)
    return pen


class GraphEditor(QGraphicsView):
    """Curves of channels with keys and handles; see the module docstring.

    Signals
    -------
    previewed(dict)
        Channel name -> FCurve during a drag.
    edited(dict)
        Channel name -> FCurve at the end of a gesture (changed channels only).
    selection_changed()
    """

    previewed = Signal(dict)
    edited = Signal(dict)
    selection_changed = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setScene(QGraphicsScene(self))
        self.scene().setSceneRect(-1e6, -1e6, 2e6, 2e6)
        self.setRenderHint(QPainter.RenderHint.Antialiasing)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.NoAnchor)
        self.setResizeAnchor(QGraphicsView.ViewportAnchor.NoAnchor)
        self.setBackgroundBrush(QColor(48, 48, 48))
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setViewportUpdateMode(QGraphicsView.ViewportUpdateMode.FullViewportUpdate)
        #: Snap moved keys to whole frames.
        self.snap = True
        self._curves: dict[str, FCurve] = {}
        self._shown: dict[str, FCurve] = {}
        self._colors: dict[str, QColor] = {}
        self._guides: dict[str, tuple[np.ndarray, np.ndarray, QColor]] = {}
        self._selected: set[tuple[str, int]] = set()
        self._current: float | None = None
        self._press: QPoint | None = None
        self._press_scene = QPointF()
        self._pick: Pick | None = None
        self._dragging = False
        self._panning: QPoint | None = None
        self._band = QRubberBand(QRubberBand.Shape.Rectangle, self.viewport())
        self._menu: QMenu | None = None
        self._press_selection: frozenset[tuple[str, int]] = frozenset()

    def sizeHint(self) -> QSize:
        return QSize(640, 360)

    # -- model ------------------------------------------------------------------------------

    @property
    def curves(self) -> dict[str, FCurve]:
        """The curves shown, channel name -> FCurve."""
        return dict(self._curves)

    @property
    def selected(self) -> frozenset[tuple[str, int]]:
        """Selected keys as (channel, key index)."""
        return frozenset(self._selected)

    def set_curves(self, curves: Mapping[str, FCurve],
                   colors: Mapping[str, QColor] | None = None) -> None:
        """Show ``curves`` (channel -> FCurve, drawn in this order); selection of keys that are
        still there is kept.  Emits nothing."""
        self._curves = dict(curves)
        for i, name in enumerate(self._curves):
            if colors and name in colors:
                self._colors[name] = QColor(colors[name])
            elif name not in self._colors:
                self._colors[name] = PALETTE[i % len(PALETTE)]
        self._selected = {(c, i) for c, i in self._selected
                          if c in self._curves and i < len(self._curves[c])}
        self._show(self._curves)

    def set_guides(self, guides: Mapping[str, tuple[np.ndarray, np.ndarray]],
                   colors: Mapping[str, QColor] | None = None) -> None:
        """Read-only sampled curves drawn dashed under the editable ones (name -> frames,
        values), e.g. a joint's Euler angles from :func:`geometry.fcurve.euler_degrees`."""
        self._guides = {}
        for i, (name, (xs, ys)) in enumerate(guides.items()):
            color = QColor(colors[name]) if colors and name in colors else PALETTE[
                (i + 3) % len(PALETTE)]
            self._guides[name] = (np.asarray(xs, float), np.asarray(ys, float), color)
        self._show(self._shown or self._curves)

    def set_current_frame(self, frame: float | None) -> None:
        self._current = frame
        self.viewport().update()

    def select(self, keys: set[tuple[str, int]]) -> None:
        self._selected = {k for k in keys if k[0] in self._curves}
        self._show(self._shown or self._curves)
        self.selection_changed.emit()

    # -- coordinates --------------------------------------------------------------------------

    def view_pos(self, frame: float, value: float) -> QPoint:
        """Viewport pixel of the point ``(frame, value)``."""
        return self.mapFromScene(QPointF(frame, -value))

    def data_at(self, pos: QPoint | QPointF) -> tuple[float, float]:
        """``(frame, value)`` under a viewport pixel."""
        p = self.mapToScene(QPoint(round(pos.x()), round(pos.y())))
        return p.x(), -p.y()

    def visible_rect(self) -> QRectF:
        """The (frame, value) rectangle shown: x = frames, y = values (not flipped)."""
        r = self.mapToScene(self.viewport().rect()).boundingRect()
        return QRectF(r.left(), -r.bottom(), r.width(), r.height())

    def frame_all(self) -> None:
        self._frame([(c, i) for c, cu in self._curves.items() for i in range(len(cu))])

    def frame_selected(self) -> None:
        self._frame(sorted(self._selected) or None)

    def _frame(self, keys: list[tuple[str, int]] | None) -> None:
        if not keys:
            return
        pts = []
        for c, i in keys:
            k = self._curves[c].keys[i]
            pts.append((k.frame, k.value))
            if self._handles_shown(self._curves[c], i):
                pts += [k.left, k.right]
        xs = np.array([p[0] for p in pts])
        ys = np.array([p[1] for p in pts])
        # One key alone: ten frames and a tenth of its value (at least 0.1) around it.
        w = max(xs.max() - xs.min(), 10.0)
        h = max(ys.max() - ys.min(), 0.1 * max(1.0, abs(ys).max()))
        vw = max(self.viewport().width() - 2 * FRAME_MARGIN, 10)
        vh = max(self.viewport().height() - 2 * FRAME_MARGIN, 10)
        sx, sy = vw / w, vh / h
        self.resetTransform()
        self.scale(sx, sy)
        self.centerOn(QPointF(0.5 * (xs.min() + xs.max()), -0.5 * (ys.min() + ys.max())))
        self._show(self._shown or self._curves)

    # -- drawing ------------------------------------------------------------------------------

    def _handles_shown(self, curve: FCurve, i: int) -> bool:
        keys = curve.keys
        return keys[i].interpolation == BEZIER or (i > 0 and keys[i - 1].interpolation == BEZIER)

    def _show(self, curves: Mapping[str, FCurve]) -> None:
        self._shown = dict(curves)
        scene = self.scene()
        scene.clear()
        for xs, ys, color in self._guides.values():
            path = QPainterPath()
            if xs.size:
                path.moveTo(xs[0], -ys[0])
                for xi, yi in zip(xs[1:], ys[1:]):
                    path.lineTo(xi, -yi)
            pen = _pen(color, 1.5)
            pen.setStyle(Qt.PenStyle.DashLine)
            scene.addPath(path, pen).setZValue(-1)
        for name, curve in curves.items():
            color = self._colors.get(name, PALETTE[0])
            scene.addItem(self._curve_item(curve, color))
            for i, k in enumerate(curve.keys):
                sel = (name, i) in self._selected
                if self._handles_shown(curve, i):
                    for h in (k.left, k.right):
                        line = QGraphicsLineItem(k.frame, -k.value, h[0], -h[1])
                        line.setPen(_pen(SELECTED if sel else HANDLE_COLOR, 1.0))
                        scene.addItem(line)
                        scene.addItem(self._marker(h, sel, round_=True))
                scene.addItem(self._marker((k.frame, k.value), sel, round_=False))
        self.viewport().update()

    def _curve_item(self, curve: FCurve, color: QColor) -> QGraphicsPathItem:
        path = QPainterPath()
        if len(curve):
            f = curve.frames
            xs = [np.array([f[0] - 1e5])]
            for a, b in itertools.pairwise(f):
                xs.append(np.linspace(a, b, _SAMPLES_PER_SEGMENT, endpoint=False))
            xs.append(np.array([f[-1], f[-1] + 1e5]))
            x = np.concatenate(xs)
            y = curve.evaluate(x)
            path.moveTo(x[0], -y[0])
            for xi, yi in zip(x[1:], y[1:]):
                path.lineTo(xi, -yi)
        item = QGraphicsPathItem(path)
        item.setPen(_pen(color, 2.0))
        return item

    def _marker(self, p: tuple[float, float], selected: bool, *, round_: bool) -> QGraphicsItem:
        r = QRectF(-3.5, -3.5, 7, 7) if round_ else QRectF(-4.5, -4.5, 9, 9)
        item = QGraphicsEllipseItem(r) if round_ else QGraphicsRectItem(r)
        item.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations)
        item.setPos(p[0], -p[1])
        item.setPen(_pen(QColor(0, 0, 0), 1.0))
        item.setBrush(QBrush(SELECTED if selected else (HANDLE_COLOR if round_ else KEY_COLOR)))
        if not round_:
            item.setRotation(45)
        item.setZValue(2 if round_ else 3)
        return item

    def drawBackground(self, painter: QPainter, rect: QRectF) -> None:
        super().drawBackground(painter, rect)
        painter.save()
        painter.resetTransform()
        vr = self.viewport().rect()
        vis = self.visible_rect()
        painter.setPen(QPen(QColor(62, 62, 62), 1))
        for x in _ticks(vis.left(), vis.right(), vr.width() / 80):
            px = self.view_pos(x, 0).x()
            painter.drawLine(px, 0, px, vr.height())
        for y in _ticks(vis.top(), vis.bottom(), vr.height() / 50):
            py = self.view_pos(0, y).y()
            painter.drawLine(0, py, vr.width(), py)
        painter.setPen(QPen(QColor(150, 150, 150), 1))
        for x in _ticks(vis.left(), vis.right(), vr.width() / 80):
            painter.drawText(self.view_pos(x, 0).x() + 3, vr.height() - 4, f"{x:g}")
        for y in _ticks(vis.top(), vis.bottom(), vr.height() / 50):
            painter.drawText(3, self.view_pos(0, y).y() - 3, f"{y:.4g}")
        painter.restore()

    def drawForeground(self, painter: QPainter, rect: QRectF) -> None:
        painter.save()
        painter.resetTransform()
        if self._current is not None:
            px = self.view_pos(self._current, 0).x()
            painter.setPen(QPen(CURRENT_COLOR, 2))
            painter.drawLine(px, 0, px, self.viewport().height())
        # The channels' names in their colours, top right.
        fm = painter.fontMetrics()
        right = self.viewport().width() - 8
        for row, name in enumerate(self._curves):
            y = 8 + (row + 1) * (fm.height() + 2)
            w = fm.horizontalAdvance(name)
            painter.setPen(QPen(self._colors[name], 3))
            painter.drawLine(right - w - 24, y - fm.ascent() // 2, right - w - 8,
                             y - fm.ascent() // 2)
            painter.setPen(QPen(QColor(220, 220, 220), 1))
            painter.drawText(right - w, y, name)
        painter.restore()

    # -- picking ------------------------------------------------------------------------------

    def pick(self, pos: QPoint | QPointF) -> Pick | None:
        """The handle (of a shown pair) or key nearest to a viewport pixel, within
        :data:`PICK_RADIUS`; handles first, as they lie over keys."""
        best: tuple[float, Pick] | None = None
        for name, curve in self._curves.items():
            for i, k in enumerate(curve.keys):
                cands = [(Pick(name, i), (k.frame, k.value), 0.5)]
                if self._handles_shown(curve, i):
                    cands += [(Pick(name, i, "left"), k.left, 0.0),
                              (Pick(name, i, "right"), k.right, 0.0)]
                for p, (x, y), bias in cands:
                    v = self.view_pos(x, y)
                    d = math.hypot(v.x() - pos.x(), v.y() - pos.y())
                    if d <= PICK_RADIUS and (best is None or d + bias < best[0]):
                        best = (d + bias, p)
        return None if best is None else best[1]

    # -- mouse --------------------------------------------------------------------------------

    def mousePressEvent(self, event: QMouseEvent) -> None:
        pos = event.position().toPoint()
        if event.button() == Qt.MouseButton.MiddleButton:
            self._panning = pos
            return
        if event.button() != Qt.MouseButton.LeftButton:
            return
        self.setFocus()
        shift = bool(event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        self._press, self._press_scene = pos, self.mapToScene(pos)
        self._dragging = False
        self._pick = self.pick(pos)
        if self._pick is not None:
            key = (self._pick.channel, self._pick.index)
            if self._pick.side is None:
                if shift:
                    self._selected ^= {key}
                elif key not in self._selected:
                    self._selected = {key}
            elif shift:
                self._selected.add(key)
            else:
                self._selected = {key}
            self._show(self._curves)
            self.selection_changed.emit()
            self._press_selection = frozenset(self._selected)
        else:
            self._band.setGeometry(QRect(pos, QSize()))
            self._band.show()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        pos = event.position().toPoint()
        if self._panning is not None:
            d = self.mapToScene(pos) - self.mapToScene(self._panning)
            self.translate(d.x(), d.y())
            self._panning = pos
            self.viewport().update()
            return
        if self._press is None:
            return
        if not self._dragging and (pos - self._press).manhattanLength() < DRAG_THRESHOLD:
            return
        self._dragging = True
        if self._pick is None:
            self._band.setGeometry(QRect(self._press, pos).normalized())
            return
        preview = self._dragged(pos)
        self._show({**self._curves, **preview})
        self.previewed.emit(preview)

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        if event.button() == Qt.MouseButton.MiddleButton:
            self._panning = None
            return
        if event.button() != Qt.MouseButton.LeftButton or self._press is None:
            return
        pos = event.position().toPoint()
        shift = bool(event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        if self._pick is None:
            self._band.hide()
            rect = QRect(self._press, pos).normalized()
            inside = {(c, i) for c, cu in self._curves.items() for i, k in enumerate(cu.keys)
                      if rect.contains(self.view_pos(k.frame, k.value))}
            self._selected = (self._selected | inside) if shift else inside
            self._show(self._curves)
            self.selection_changed.emit()
        elif self._dragging:
            new = self._dragged(pos)
            self._commit(new)
        self._press, self._pick, self._dragging = None, None, False

    def _commit(self, new: dict[str, FCurve]) -> None:
        changed = {c: cu for c, cu in new.items() if cu != self._curves[c]}
        self._curves.update(new)
        self._show(self._curves)
        if changed:
            self.edited.emit(changed)

    def _dragged(self, pos: QPoint) -> dict[str, FCurve]:
        """The curves with the pressed key's selection (or handle) dragged to ``pos``; the
        selection follows the moved keys."""
        assert self._pick is not None
        now = self.mapToScene(pos)
        if self._pick.side is not None:
            c = self._curves[self._pick.channel]
            return {self._pick.channel: c.with_handle(self._pick.index, self._pick.side,
                                                      (now.x(), -now.y()))}
        d_frame = now.x() - self._press_scene.x()
        d_value = -(now.y() - self._press_scene.y())
        if self.snap:  # the pressed key lands on a whole frame, the others move with it
            pressed = self._curves[self._pick.channel].keys[self._pick.index].frame
            d_frame = float(round(pressed + d_frame)) - pressed
        out: dict[str, FCurve] = {}
        moved: set[tuple[str, int]] = set()
        for name, curve in self._curves.items():
            idx = sorted(i for c, i in self._press_selection if c == name)
            if not idx:
                continue
            out[name] = curve.moved(idx, d_frame, d_value)
            targets = {curve.keys[i].frame + d_frame for i in idx}
            moved |= {(name, j) for j, k in enumerate(out[name].keys) if k.frame in targets}
        self._selected = moved
        return out

    def wheelEvent(self, event: QWheelEvent) -> None:
        steps = event.angleDelta().y() / 120.0
        if steps == 0:
            return
        f = 1.15**steps
        mods = event.modifiers()
        fx = 1.0 if mods & Qt.KeyboardModifier.ShiftModifier else f
        fy = 1.0 if mods & Qt.KeyboardModifier.ControlModifier else f
        anchor = self.mapToScene(event.position().toPoint())
        self.scale(fx, fy)
        after = self.mapToScene(event.position().toPoint())
        d = after - anchor
        self.translate(d.x(), d.y())
        self.viewport().update()

    # -- keys ---------------------------------------------------------------------------------

    def keyPressEvent(self, event: QKeyEvent) -> None:
        key = event.key()
        mods = event.modifiers()
        keypad = bool(mods & Qt.KeyboardModifier.KeypadModifier)
        if key in (Qt.Key.Key_Home, Qt.Key.Key_F):
            self.frame_all()
        elif key == Qt.Key.Key_Period and keypad:
            self.frame_selected()
        elif key == Qt.Key.Key_A and mods & Qt.KeyboardModifier.AltModifier:
            self.select(set())
        elif key == Qt.Key.Key_A:
            self.select({(c, i) for c, cu in self._curves.items() for i in range(len(cu))})
        elif key in (Qt.Key.Key_X, Qt.Key.Key_Delete):
            self.delete_selected()
        elif key == Qt.Key.Key_V:
            self._popup("Handle Type", HANDLE_TYPES, self.set_handle_type)
        elif key == Qt.Key.Key_T:
            self._popup("Interpolation", INTERPOLATIONS, self.set_interpolation)
        else:
            super().keyPressEvent(event)

    def _popup(self, title: str, names: tuple[str, ...], apply: Callable[[str], None]) -> None:
        if not self._selected:
            return
        menu = QMenu(title, self)
        for name in names:
            act = QAction(_title(name), menu)
            act.setData(name)
            act.triggered.connect(lambda _=False, n=name: apply(n))
            menu.addAction(act)
        self._menu = menu
        menu.popup(QCursor.pos())

    @property
    def menu(self) -> QMenu | None:
        """The last handle-type or interpolation menu popped up."""
        return self._menu

    def _per_channel(self) -> dict[str, list[int]]:
        out: dict[str, list[int]] = {}
        for c, i in sorted(self._selected):
            out.setdefault(c, []).append(i)
        return out

    def set_handle_type(self, handle_type: str) -> None:
        """Give the selected keys ``handle_type``; emits ``edited``."""
        self._commit({c: self._curves[c].with_handle_type(idx, handle_type)
                      for c, idx in self._per_channel().items()})

    def set_interpolation(self, interpolation: str) -> None:
        """Give the selected keys' segments ``interpolation``; emits ``edited``."""
        self._commit({c: self._curves[c].with_interpolation(idx, interpolation)
                      for c, idx in self._per_channel().items()})

    def delete_selected(self) -> None:
        """Delete the selected keys (a curve keeps at least one); emits ``edited``."""
        new = {}
        for c, idx in self._per_channel().items():
            if len(idx) < len(self._curves[c]):
                new[c] = self._curves[c].without(idx)
        self._selected = set()
        self._commit(new)


def _title(name: str) -> str:
    return name.replace("_", " ").title().replace("In Out", "In/Out")


def _ticks(lo: float, hi: float, count: float) -> list[float]:
    """Round numbers between ``lo`` and ``hi``, about ``count`` of them."""
    span = hi - lo
    if not (span > 0 and math.isfinite(span)) or count < 1:
        return []
    raw = span / count
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step) * step
    n = int((hi - first) / step) + 1
    return [round(first + i * step, 10) for i in range(max(0, min(n, 200)))]
