"""The dope sheet: one row of keys per joint under a summary row, for timing edits across joints
as in Blender's Dope Sheet.

A view with intents: it shows the rows it is given (:meth:`DopeSheet.set_rows`, row name ->
:class:`geometry.fcurve.FCurve`, a joint's timing curve) and emits the curves a gesture makes,
``edited(dict)`` (row -> new curve, changed rows only) once per finished gesture, and
``previewed(dict)`` while a gesture runs.

Mouse: a click selects a key (Shift adds or removes; a summary key stands for every key on its
frame), a drag on a key moves the selected keys by whole frames, a drag on empty space
box-selects.  Keys, as Blender's: G grabs, S scales the selected keys' times about the current
frame, Shift+D duplicates them and grabs the copies (a click or Enter confirms, Esc or a right
click cancels), X or Delete deletes them, A selects all, Alt+A none, Home frames all keys.
Each key's shape says its segment's interpolation (diamond: slow-in/slow-out, a dotted diamond
Bézier, a triangle pointing into the slow end for an ease in or out, circle linear, square
constant); its tooltip names it.

A plain QWidget painting its rows, as :class:`widgets.timeline.KeyTrack` does: rows of markers
need no scene graph.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

from PySide6.QtCore import QEvent, QPoint, QPointF, QRect, QRectF, QSize, Qt, Signal
from PySide6.QtGui import (
    QColor,
    QCursor,
    QHelpEvent,
    QKeyEvent,
    QMouseEvent,
    QPainter,
    QPaintEvent,
    QPen,
    QPolygonF,
)
from PySide6.QtWidgets import QRubberBand, QToolTip, QWidget

from geometry.fcurve import BEZIER, FCurve

logger = logging.getLogger(__name__)

SUMMARY = "Summary"
ROW_HEIGHT = 22
NAME_WIDTH = 150
MARGIN = 12
DRAG_THRESHOLD = 3.0
KEY_SIZE = 11.0
KEY_COLOR = QColor(220, 220, 220)
SELECTED_COLOR = QColor(255, 170, 40)
CURRENT_COLOR = QColor(90, 160, 255)

Sel = tuple[str, int]


def key_shape(interpolation: str) -> str:
    """The marker of a key whose segment has ``interpolation``: ``"diamond"``,
    ``"bezier"``, ``"in"``, ``"out"``, ``"circle"`` or ``"square"``."""
    if interpolation == BEZIER:
        return "bezier"
    if interpolation == "CONSTANT":
        return "square"
    if interpolation == "LINEAR":
        return "circle"
    if interpolation.endswith("_IN_OUT"):
        return "diamond"
    return "in" if interpolation.endswith("_IN") else "out"


class DopeSheet(QWidget):
    """Rows of keys; see the module docstring.

    Signals
    -------
    previewed(dict)
        Row name -> FCurve while a move, scale or duplicate runs.
    edited(dict)
        Row name -> FCurve when a gesture ends (changed rows only).
    """

    previewed = Signal(dict)
    edited = Signal(dict)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setMouseTracking(True)
        self._rows: dict[str, FCurve] = {}
        self._shown: dict[str, FCurve] = {}
        self._selected: set[Sel] = set()
        self._start, self._end = 1.0, 100.0
        self._current = 1.0
        self._press: QPoint | None = None
        self._press_hit = False
        self._mode: str | None = None  # "grab" or "scale"
        self._mode_x = 0.0
        self._mode_base: dict[str, FCurve] = {}
        self._mode_sel: set[Sel] = set()
        self._duplicate = False
        self._mouse_grab = False
        self._last_x = 0.0
        self._band = QRubberBand(QRubberBand.Shape.Rectangle, self)

    def sizeHint(self) -> QSize:
        return QSize(640, ROW_HEIGHT * 8)

    # -- model ------------------------------------------------------------------------------

    @property
    def rows(self) -> dict[str, FCurve]:
        return dict(self._rows)

    @property
    def selected(self) -> frozenset[Sel]:
        """Selected keys as (row, key index)."""
        return frozenset(self._selected)

    @property
    def mode(self) -> str | None:
        """The modal gesture running (``"grab"``, ``"scale"``) or None."""
        return self._mode

    def set_rows(self, rows: Mapping[str, FCurve]) -> None:
        """Show ``rows`` (name -> curve, in this order).  Emits nothing."""
        self._rows = dict(rows)
        self._shown = dict(rows)
        self._selected = {(r, i) for r, i in self._selected
                          if r in self._rows and i < len(self._rows[r])}
        self.setMinimumHeight(ROW_HEIGHT * (len(rows) + 1) + 4)
        self.update()

    def set_range(self, start: float, end: float) -> None:
        """The frames shown from the left edge to the right."""
        self._start, self._end = float(start), float(max(end, start + 1))
        self.update()

    def set_current_frame(self, frame: float) -> None:
        """The current frame (the pivot of a scale)."""
        self._current = float(frame)
        self.update()

    def select(self, keys: set[Sel]) -> None:
        self._selected = {k for k in keys if k[0] in self._rows}
        self.update()

    def frame_all(self) -> None:
        frames = [f for c in self._rows.values() for f in c.frames]
        if frames:
            lo, hi = min(frames), max(frames)
            pad = max(1.0, 0.05 * (hi - lo))
            self.set_range(lo - pad, hi + pad)

    # -- coordinates --------------------------------------------------------------------------

    def x_of_frame(self, frame: float) -> float:
        width = max(1.0, self.width() - NAME_WIDTH - 2 * MARGIN)
        return NAME_WIDTH + MARGIN + (frame - self._start) / (self._end - self._start) * width

    def frame_at(self, x: float) -> float:
        width = max(1.0, self.width() - NAME_WIDTH - 2 * MARGIN)
        return self._start + (x - NAME_WIDTH - MARGIN) / width * (self._end - self._start)

    def row_y(self, row: int) -> float:
        """Centre of row ``row`` (0 is the summary)."""
        return row * ROW_HEIGHT + ROW_HEIGHT / 2

    def key_pos(self, row: str, frame: float) -> QPoint:
        """Pixel of a key marker (``row`` may be :data:`SUMMARY`)."""
        r = 0 if row == SUMMARY else list(self._rows).index(row) + 1
        return QPoint(round(self.x_of_frame(frame)), round(self.row_y(r)))

    def key_at(self, pos: QPoint | QPointF) -> set[Sel]:
        """The keys a marker under ``pos`` stands for (all on its frame for a summary marker)."""
        row = int(pos.y() // ROW_HEIGHT)
        names = list(self._shown)
        if row < 0 or row > len(names):
            return set()
        cands = ([(n, i, k.frame) for n in names for i, k in enumerate(self._shown[n].keys)]
                 if row == 0 else
                 [(names[row - 1], i, k.frame) for i, k in enumerate(self._shown[names[row - 1]]
                                                                      .keys)])
        best = min(cands, key=lambda c: abs(self.x_of_frame(c[2]) - pos.x()), default=None)
        if best is None or abs(self.x_of_frame(best[2]) - pos.x()) > KEY_SIZE * 0.75:
            return set()
        return {(n, i) for n, i, f in cands if f == best[2]}

    # -- painting -----------------------------------------------------------------------------

    def paintEvent(self, event: QPaintEvent) -> None:
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), QColor(45, 45, 45))
        names = list(self._shown)
        for r in range(len(names) + 1):
            band = QRectF(0, r * ROW_HEIGHT, self.width(), ROW_HEIGHT)
            shade = 58 if r == 0 else 48 + 6 * (r % 2)
            p.fillRect(band, QColor(shade, shade, shade))
        p.fillRect(QRectF(0, 0, NAME_WIDTH, self.height()), QColor(38, 38, 38))
        p.setPen(QPen(QColor(210, 210, 210)))
        for r, name in enumerate([SUMMARY, *names]):
            p.drawText(QRectF(8, r * ROW_HEIGHT, NAME_WIDTH - 12, ROW_HEIGHT),
                       Qt.AlignmentFlag.AlignVCenter, name)
        x = self.x_of_frame(self._current)
        p.setPen(QPen(CURRENT_COLOR, 2))
        p.drawLine(QPointF(x, 0), QPointF(x, self.height()))
        p.setClipRect(QRectF(NAME_WIDTH, 0, self.width() - NAME_WIDTH, self.height()))
        summary: dict[float, bool] = {}
        for r, name in enumerate(names, start=1):
            for i, k in enumerate(self._shown[name].keys):
                sel = (name, i) in self._selected
                summary[k.frame] = summary.get(k.frame, False) or sel
                self._draw_key(p, QPointF(self.x_of_frame(k.frame), self.row_y(r)),
                               key_shape(k.interpolation), sel)
        for f, sel in summary.items():
            self._draw_key(p, QPointF(self.x_of_frame(f), self.row_y(0)), "diamond", sel,
                           size=KEY_SIZE + 2)
        p.end()

    def _draw_key(self, p: QPainter, c: QPointF, shape: str, selected: bool,
                  size: float = KEY_SIZE) -> None:
        h = size / 2
        p.setPen(QPen(QColor(0, 0, 0), 1))
        p.setBrush(SELECTED_COLOR if selected else KEY_COLOR)
        if shape == "circle":
            p.drawEllipse(c, h * 0.8, h * 0.8)
            return
        if shape == "square":
            p.drawRect(QRectF(c.x() - h * 0.8, c.y() - h * 0.8, 1.6 * h, 1.6 * h))
            return
        pts = {"in": ((-h, -h), (h, 0), (-h, h)), "out": ((h, -h), (-h, 0), (h, h))}.get(
            shape, ((0, -h), (h, 0), (0, h), (-h, 0)))
        p.drawPolygon(QPolygonF([QPointF(c.x() + dx, c.y() + dy) for dx, dy in pts]))
        if shape == "bezier":
            p.setBrush(QColor(0, 0, 0))
            p.drawEllipse(c, 1.8, 1.8)

    def event(self, event: QEvent) -> bool:
        if event.type() == QEvent.Type.ToolTip:
            assert isinstance(event, QHelpEvent)
            hits = sorted(self.key_at(event.pos()))
            if hits:
                QToolTip.showText(event.globalPos(), self.describe(hits), self)
            else:
                QToolTip.hideText()
                event.ignore()
            return True
        return super().event(event)

    def describe(self, keys: list[Sel]) -> str:
        """Tooltip text of a marker: its frame and each row's interpolation."""
        frame = self._shown[keys[0][0]].keys[keys[0][1]].frame
        lines = [f"frame {frame:g}"]
        for name, i in keys:
            lines.append(f"{name}: {self._shown[name].keys[i].interpolation}")
        return "\n".join(lines)

    # -- gestures -----------------------------------------------------------------------------

    def _start_mode(self, mode: str, x: float, *, duplicate: bool = False) -> None:
        if not self._selected:
            return
        self._mode, self._mode_x, self._duplicate = mode, x, duplicate
        self._mouse_grab = False
        self._mode_base = dict(self._rows)
        self._mode_sel = set(self._selected)
        self.setFocus()

    def _mode_curves(self, x: float) -> dict[str, FCurve]:
        """The rows changed by the running gesture with the cursor at ``x``; the selection
        moves to the keys it moved."""
        per_row: dict[str, list[int]] = {}
        for name, i in sorted(self._mode_sel):
            per_row.setdefault(name, []).append(i)
        out: dict[str, FCurve] = {}
        sel: set[Sel] = set()
        for name, idx in per_row.items():
            base = self._mode_base[name]
            old = [base.keys[i].frame for i in idx]
            if self._mode == "scale":
                x0 = self._mode_x - self.x_of_frame(self._current)
                factor = (x - self.x_of_frame(self._current)) / x0 if abs(x0) > 1 else 1.0
                targets = {round(self._current + factor * (f - self._current)) for f in old}
                out[name] = base.scaled(idx, self._current, factor)
            else:
                d = float(round(self.frame_at(x) - self.frame_at(self._mode_x)))
                targets = {f + d for f in old}
                out[name] = base.duplicated(idx, d) if self._duplicate else base.moved(idx, d)
            sel |= {(name, j) for j, k in enumerate(out[name].keys) if k.frame in targets}
        self._selected = sel
        return out

    def _update_mode(self, x: float) -> None:
        preview = self._mode_curves(x)
        self._shown = {**self._mode_base, **preview}
        self.update()
        self.previewed.emit(preview)

    def _finish_mode(self, x: float) -> None:
        new = self._mode_curves(x)
        self._mode = None
        self._commit(new)

    def _cancel_mode(self) -> None:
        self._mode = None
        self._selected = set(self._mode_sel)
        self._shown = dict(self._rows)
        self.update()

    def _commit(self, new: Mapping[str, FCurve]) -> None:
        changed = {n: c for n, c in new.items() if c != self._rows[n]}
        self._rows.update(new)
        self._shown = dict(self._rows)
        self.update()
        if changed:
            self.edited.emit(changed)

    def delete_selected(self) -> None:
        """Delete the selected keys (a row keeps at least one); emits ``edited``."""
        new = {}
        for name in self._rows:
            idx = [i for n, i in self._selected if n == name]
            if idx and len(idx) < len(self._rows[name]):
                new[name] = self._rows[name].without(idx)
        self._selected = set()
        self._commit(new)

    # -- events -------------------------------------------------------------------------------

    def mousePressEvent(self, event: QMouseEvent) -> None:
        pos = event.position()
        if self._mode is not None:
            if event.button() == Qt.MouseButton.LeftButton:
                self._finish_mode(pos.x())
            else:
                self._cancel_mode()
            return
        if event.button() != Qt.MouseButton.LeftButton:
            return
        self._last_x = pos.x()
        self.setFocus()
        shift = bool(event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
        hits = self.key_at(pos)
        self._press = pos.toPoint()
        self._press_hit = bool(hits)
        if hits:
            if shift:
                self._selected = (self._selected - hits if hits <= self._selected
                                  else self._selected | hits)
            elif not hits <= self._selected:
                self._selected = set(hits)
            self.update()
        else:
            self._band.setGeometry(QRect(self._press, QSize()))
            self._band.show()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        pos = event.position()
        self._last_x = pos.x()
        if self._mode is not None:
            self._update_mode(pos.x())
            return
        if self._press is None:
            return
        if not self._press_hit:
            self._band.setGeometry(QRect(self._press, pos.toPoint()).normalized())
            return
        if (pos.toPoint() - self._press).manhattanLength() >= DRAG_THRESHOLD:
            self._start_mode("grab", self._press.x())
            self._press = None
            if self._mode is not None:
                self._mouse_grab = True
                self._update_mode(pos.x())

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        if event.button() != Qt.MouseButton.LeftButton:
            return
        pos = event.position()
        if self._mode is not None and self._mouse_grab:
            self._finish_mode(pos.x())
            return
        if self._press is not None and not self._press_hit:
            self._band.hide()
            rect = QRect(self._press, pos.toPoint()).normalized()
            shift = bool(event.modifiers() & Qt.KeyboardModifier.ShiftModifier)
            inside = {(n, i) for r, n in enumerate(self._rows, start=1)
                      for i, k in enumerate(self._rows[n].keys)
                      if rect.contains(self.key_pos(n, k.frame))}
            if rect.top() <= self.row_y(0) <= rect.bottom():  # the summary row takes columns
                inside |= {(n, i) for n in self._rows for i, k in enumerate(self._rows[n].keys)
                           if rect.left() <= self.x_of_frame(k.frame) <= rect.right()}
            self._selected = (self._selected | inside) if shift else inside
            self.update()
        self._press = None

    def keyPressEvent(self, event: QKeyEvent) -> None:
        key, mods = event.key(), event.modifiers()
        # A key carries no position: where the pointer is now (its last move event may not have
        # been delivered yet), else where it was last seen over the sheet.
        here = self.mapFromGlobal(QCursor.pos())
        x = float(here.x()) if self.rect().contains(here) else self._last_x
        if self._mode is not None:
            if key in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
                self._finish_mode(x)
            elif key == Qt.Key.Key_Escape:
                self._cancel_mode()
            return
        shift = bool(mods & Qt.KeyboardModifier.ShiftModifier)
        if key == Qt.Key.Key_D and shift:
            self._start_mode("grab", x, duplicate=True)
        elif key == Qt.Key.Key_G:
            self._start_mode("grab", x)
        elif key == Qt.Key.Key_S:
            self._start_mode("scale", x)
        elif key in (Qt.Key.Key_X, Qt.Key.Key_Delete):
            self.delete_selected()
        elif key == Qt.Key.Key_A and mods & Qt.KeyboardModifier.AltModifier:
            self.select(set())
        elif key == Qt.Key.Key_A:
            self.select({(n, i) for n, c in self._rows.items() for i in range(len(c))})
        elif key == Qt.Key.Key_Home:
            self.frame_all()
        else:
            super().keyPressEvent(event)
