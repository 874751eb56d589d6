"""Dragging key markers and asking for a key's context menu on a :class:`widgets.timeline.KeyTrack`.

An event filter, so the track itself stays a plain view: a left press on a marker and a drag of
more than a few pixels previews the key at the frame under the cursor, and the release emits
``key_moved(source, target)``; a right click on a marker emits ``key_menu_requested``.  A press
still reaches the track (it moves the current frame to the key, as a click does).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from PySide6.QtCore import QEvent, QObject, QPoint, Qt, Signal
from PySide6.QtGui import QContextMenuEvent, QHelpEvent, QMouseEvent
from PySide6.QtWidgets import QToolTip

from widgets.timeline import KeyTrack

logger = logging.getLogger(__name__)

#: a press that moves less than this (pixels) is a click, not a drag
DRAG_THRESHOLD = 3.0


class KeyTrackEditor(QObject):
    """Drag and context-menu intents of the key markers of ``track``.

    Signals
    -------
    key_moved(int, int)
        A marker was dragged from the first frame to the second.
    key_menu_requested(int, QPoint)
        A right click on the marker of this frame, at this global position.
    """

    key_moved = Signal(int, int)
    key_menu_requested = Signal(int, QPoint)

    def __init__(self, track: KeyTrack) -> None:
        super().__init__(track)
        self.track = track
        self._press: tuple[int, float] | None = None  # (key frame, press x)
        self._dragging = False
        self._shown_keys: tuple[int, ...] = ()
        #: text of a marker's tooltip (frame -> text); None: the track's own tooltip
        self.describe: Callable[[int], str] | None = None
        track.installEventFilter(self)
        track.setMouseTracking(False)

    def marker_at(self, x: float, y: float) -> int | None:
        """The key frame whose marker is under ``(x, y)`` (a few pixels of slack), or None."""
        best, best_d = None, 1e9
        for f, r in self.track.marker_rects():
            grown = r.adjusted(-3, -4, 3, 4)
            if grown.contains(x, y):
                d = abs(r.center().x() - x)
                if d < best_d:
                    best, best_d = f, d
        return best

    @property
    def dragging(self) -> bool:
        return self._dragging

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if obj is not self.track:
            return False
        et = event.type()
        if et == QEvent.Type.MouseButtonPress:
            assert isinstance(event, QMouseEvent)
            if event.button() == Qt.MouseButton.LeftButton:
                p = event.position()
                f = self.marker_at(p.x(), p.y())
                self._press = None if f is None else (f, p.x())
                self._dragging = False
            return False
        if et == QEvent.Type.MouseMove and self._press is not None:
            assert isinstance(event, QMouseEvent)
            x = event.position().x()
            source, x0 = self._press
            if not self._dragging and abs(x - x0) >= DRAG_THRESHOLD:
                self._dragging = True
                self._shown_keys = self.track.keys
            if self._dragging:
                target = self.track.frame_at(x)
                others = [k for k in self._shown_keys if k != source]
                self.track.set_keys([*others, target])  # preview only
            return True
        if et == QEvent.Type.MouseButtonRelease and self._press is not None:
            assert isinstance(event, QMouseEvent)
            source, _ = self._press
            self._press = None
            if self._dragging:
                self._dragging = False
                self.track.set_keys(self._shown_keys)  # the document decides what is shown
                target = self.track.frame_at(event.position().x())
                if target != source:
                    self.key_moved.emit(source, target)
                return True
            return False
        if et == QEvent.Type.ToolTip and self.describe is not None:
            assert isinstance(event, QHelpEvent)
            f = self.marker_at(event.pos().x(), event.pos().y())
            if f is not None:
                QToolTip.showText(event.globalPos(), self.describe(f), self.track)
                return True
            return False
        if et == QEvent.Type.ContextMenu:
            assert isinstance(event, QContextMenuEvent)
            f = self.marker_at(event.pos().x(), event.pos().y())
            if f is not None:
                self.key_menu_requested.emit(f, event.globalPos())
                return True
        return False
