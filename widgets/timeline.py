"""The timeline dock: frame slider, current frame, play/pause, frame range, fps, key-pose track.

A view with intents: it shows the frame range and keys it is given (``set_*``) and emits what
the user asks for.  Playback is a QTimer that advances the shown frame and emits
``frame_changed``; what a frame shows is decided elsewhere.

The frame, range and rate fields are for typing a number: Enter commits it, Esc drops the typing,
and either one emits ``field_left`` so that the application hands the keyboard back to its view
(the single-key shortcuts would otherwise keep landing in the field).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable

from PySide6.QtCore import (
    QEvent,
    QObject,
    QPointF,
    QRectF,
    QSignalBlocker,
    QSize,
    Qt,
    QTimer,
    Signal,
)
from PySide6.QtGui import QColor, QKeyEvent, QMouseEvent, QPainter, QPaintEvent, QPen, QPolygonF
from PySide6.QtWidgets import (
    QAbstractSpinBox,
    QDockWidget,
    QDoubleSpinBox,
    QHBoxLayout,
    QLabel,
    QSizePolicy,
    QSlider,
    QSpinBox,
    QStyle,
    QToolButton,
    QVBoxLayout,
    QWidget,
)

logger = logging.getLogger(__name__)

MAX_FRAME = 100_000
KEY_COLOR = QColor(240, 190, 40)
CURRENT_COLOR = QColor(90, 160, 255)


class KeyTrack(QWidget):
    """A strip showing key-pose markers over the frame range; a click asks for that frame.

    Signals
    -------
    frame_clicked(int)
        The frame under a left click.
    """

    frame_clicked = Signal(int)

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self._start, self._end, self._current = 1, 120, 1
        self._keys: tuple[int, ...] = ()
        self.setMinimumHeight(18)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Fixed)
        self.setToolTip("Key-poses")

    def sizeHint(self) -> QSize:
        return QSize(400, 18)

    @property
    def keys(self) -> tuple[int, ...]:
        return self._keys

    def set_keys(self, frames: Iterable[int]) -> None:
        self._keys = tuple(sorted({int(f) for f in frames}))
        self.update()

    def set_range(self, start: int, end: int) -> None:
        self._start, self._end = int(start), int(end)
        self.update()

    def set_current(self, frame: int) -> None:
        self._current = int(frame)
        self.update()

    def x_of_frame(self, frame: int) -> float:
        """Horizontal pixel of a frame's marker centre."""
        margin = 6.0
        span = max(1, self._end - self._start)
        return margin + (frame - self._start) / span * (self.width() - 2 * margin)

    def frame_at(self, x: float) -> int:
        margin = 6.0
        span = max(1, self._end - self._start)
        t = (x - margin) / max(1.0, self.width() - 2 * margin)
        return round(min(max(t, 0.0), 1.0) * span) + self._start

    def marker_rects(self) -> list[tuple[int, QRectF]]:
        """(frame, rect) of each visible key marker."""
        h = self.height()
        s = min(12.0, h - 4.0)
        out = []
        for f in self._keys:
            if self._start <= f <= self._end:
                x = self.x_of_frame(f)
                out.append((f, QRectF(x - s / 2, (h - s) / 2, s, s)))
        return out

    def paintEvent(self, event: QPaintEvent) -> None:
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        p.fillRect(self.rect(), self.palette().base())
        mid = self.height() / 2
        p.setPen(QPen(self.palette().mid().color(), 1))
        p.drawLine(int(self.x_of_frame(self._start)), int(mid), int(self.x_of_frame(self._end)),
                   int(mid))
        x = self.x_of_frame(self._current)
        p.setPen(QPen(CURRENT_COLOR, 2))
        p.drawLine(int(x), 0, int(x), self.height())
        p.setPen(QPen(KEY_COLOR.darker(160), 1))
        p.setBrush(KEY_COLOR)
        for _, r in self.marker_rects():
            c = r.center()
            half = r.width() / 2
            diamond = QPolygonF()
            for dx, dy in ((0, -half), (half, 0), (0, half), (-half, 0)):
                diamond.append(QPointF(c.x() + dx, c.y() + dy))
            p.drawPolygon(diamond)
        p.end()

    def mousePressEvent(self, event: QMouseEvent) -> None:
        if event.button() == Qt.MouseButton.LeftButton:
            self.frame_clicked.emit(self.frame_at(event.position().x()))
        event.accept()


class TimelineWidget(QWidget):
    """Transport controls and the key-pose track.

    Signals
    -------
    frame_changed(int)
        The user (slider, spin box, key track) or playback moved the current frame.
    play_toggled(bool)
        Playback started (True) or stopped (False).
    range_changed(int, int)
        The user changed the start or end frame.
    fps_changed(float)
        The user changed the frame rate.
    field_left()
        Enter (after committing the typed number) or Esc (after dropping it) in the frame,
        start, end or fps field: the keyboard may go back to the application's view.
    """

    frame_changed = Signal(int)
    play_toggled = Signal(bool)
    range_changed = Signal(int, int)
    fps_changed = Signal(float)
    field_left = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.play_button = QToolButton(self)
        self.play_button.setCheckable(True)
        self.play_button.setToolTip("Play / pause")
        self.play_button.setIcon(self.style().standardIcon(QStyle.StandardPixmap.SP_MediaPlay))
        self.slider = QSlider(Qt.Orientation.Horizontal, self)
        self.frame_spin = QSpinBox(self)
        self.start_spin = QSpinBox(self)
        self.end_spin = QSpinBox(self)
        self.fps_spin = QDoubleSpinBox(self)
        self.key_track = KeyTrack(self)
        for s in (self.frame_spin, self.start_spin, self.end_spin):
            s.setRange(-MAX_FRAME, MAX_FRAME)
            s.setKeyboardTracking(False)
        self.frame_spin.setToolTip("Current frame")
        self.start_spin.setToolTip("First frame")
        self.end_spin.setToolTip("Last frame")
        self.fps_spin.setRange(1.0, 240.0)
        self.fps_spin.setDecimals(2)
        self.fps_spin.setSuffix(" fps")
        self.fps_spin.setKeyboardTracking(False)
        for s in self.fields:
            s.installEventFilter(self)

        top = QHBoxLayout()
        top.setContentsMargins(0, 0, 0, 0)
        top.addWidget(self.play_button)
        top.addWidget(self.slider, 1)
        top.addWidget(QLabel("Frame", self))
        top.addWidget(self.frame_spin)
        top.addWidget(QLabel("Start", self))
        top.addWidget(self.start_spin)
        top.addWidget(QLabel("End", self))
        top.addWidget(self.end_spin)
        top.addWidget(self.fps_spin)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(6, 4, 6, 4)
        lay.setSpacing(2)
        lay.addLayout(top)
        lay.addWidget(self.key_track)

        self._frame = 1
        # One single-shot precise timer, armed for the next frame's due time after each frame:
        # a repeating timer at the frame period fires a hair early now and then, finds no
        # frame due and so waits a whole period more (a 24 fps clip then drew ~21 fps on an
        # idle machine).
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setTimerType(Qt.TimerType.PreciseTimer)
        self._timer.timeout.connect(self._advance)
        self._playing = False
        self.loop = True
        #: advance by wall-clock time during playback, dropping frames when drawing is slower
        #: than the frame rate (off: one frame a tick)
        self.drop_frames = False
        self._clock_start = (0.0, 0)  # (perf_counter at play or fps change, frames played since)

        self.set_range(1, 120)
        self.set_fps(24.0)
        self.set_frame(1)

        self.slider.valueChanged.connect(self._on_user_frame)
        self.frame_spin.valueChanged.connect(self._on_user_frame)
        self.key_track.frame_clicked.connect(self._on_user_frame)
        self.start_spin.valueChanged.connect(self._on_user_range)
        self.end_spin.valueChanged.connect(self._on_user_range)
        self.fps_spin.valueChanged.connect(self._on_user_fps)
        self.play_button.toggled.connect(self._on_play_toggled)

    @property
    def fields(self) -> tuple[QAbstractSpinBox, ...]:
        """The number fields: frame, start, end, fps."""
        return (self.frame_spin, self.start_spin, self.end_spin, self.fps_spin)

    def eventFilter(self, obj: QObject, event: QEvent) -> bool:
        if event.type() != QEvent.Type.KeyPress or obj not in self.fields:
            return False
        assert isinstance(obj, QAbstractSpinBox) and isinstance(event, QKeyEvent)
        key = event.key()
        if key in (Qt.Key.Key_Return, Qt.Key.Key_Enter):
            obj.interpretText()  # commits the typed number (valueChanged)
        elif key == Qt.Key.Key_Escape:
            with QSignalBlocker(obj):
                obj.setValue(obj.value())  # shows the committed number again
        else:
            return False
        self.field_left.emit()
        return True

    # -- programmatic setters (no signals) ---------------------------------------------------------
    @property
    def frame(self) -> int:
        return self._frame

    @property
    def frame_range(self) -> tuple[int, int]:
        return self.slider.minimum(), self.slider.maximum()

    @property
    def fps(self) -> float:
        return self.fps_spin.value()

    @property
    def playing(self) -> bool:
        return self._playing

    def set_frame(self, frame: int) -> None:
        """Show ``frame`` (clamped to the range) without emitting ``frame_changed``."""
        with QSignalBlocker(self.slider), QSignalBlocker(self.frame_spin):
            self.slider.setValue(int(frame))
            self.frame_spin.setValue(self.slider.value())
        self._frame = self.slider.value()
        self.key_track.set_current(self._frame)

    def set_range(self, start: int, end: int) -> None:
        """Show a frame range without emitting ``range_changed``."""
        start, end = int(start), int(end)
        if end < start:
            raise ValueError(f"end frame {end} is before start frame {start}")
        with (
            QSignalBlocker(self.slider),
            QSignalBlocker(self.frame_spin),
            QSignalBlocker(self.start_spin),
            QSignalBlocker(self.end_spin),
        ):
            self.slider.setRange(start, end)
            self.frame_spin.setRange(start, end)
            self.start_spin.setValue(start)
            self.end_spin.setValue(end)
            self.start_spin.setMaximum(end)
            self.end_spin.setMinimum(start)
        self.key_track.set_range(start, end)
        self.set_frame(self.slider.value())

    def set_fps(self, fps: float) -> None:
        changed = float(fps) != self.fps_spin.value()
        with QSignalBlocker(self.fps_spin):
            self.fps_spin.setValue(float(fps))
        if self.playing and changed:  # the same rate again (a view refresh) keeps the clock
            self._clock_start = (time.perf_counter(), 0)
            self._schedule()

    def set_keys(self, frames: Iterable[int]) -> None:
        self.key_track.set_keys(frames)

    def set_playing(self, playing: bool) -> None:
        """Start or stop playback (emits ``play_toggled`` when it changes)."""
        self.play_button.setChecked(bool(playing))

    # -- user intents ---------------------------------------------------------------------------
    def _interval_ms(self) -> int:
        return max(1, round(1000.0 / self.fps_spin.value()))

    def _on_user_frame(self, frame: int) -> None:
        before = self._frame
        self.set_frame(frame)
        if self._frame != before:
            self.frame_changed.emit(self._frame)

    def _on_user_range(self, _value: int) -> None:
        start, end = self.start_spin.value(), self.end_spin.value()
        self.set_range(start, end)
        self.range_changed.emit(start, end)

    def _on_user_fps(self, fps: float) -> None:
        if self.playing:
            self._clock_start = (time.perf_counter(), 0)
            self._schedule()
        self.fps_changed.emit(float(fps))

    def _on_play_toggled(self, checked: bool) -> None:
        sp = QStyle.StandardPixmap
        icon = sp.SP_MediaPause if checked else sp.SP_MediaPlay
        self.play_button.setIcon(self.style().standardIcon(icon))
        self._playing = bool(checked)
        if checked:
            self._clock_start = (time.perf_counter(), 0)
            self._schedule()
        else:
            self._timer.stop()
        self.play_toggled.emit(checked)

    def _schedule(self) -> None:
        """Arm the timer for the next frame: its due time on the clock (drop_frames), or one
        frame period from now."""
        if not self._playing:
            return
        if not self.drop_frames:
            self._timer.start(self._interval_ms())
            return
        t0, played = self._clock_start
        due = t0 + (played + 1) / self.fps_spin.value()
        self._timer.start(max(0, math.ceil(1000.0 * (due - time.perf_counter()) - 1e-6)))

    def _frames_due(self) -> int:
        """Frames the clock has moved on since the last tick (0 when the timer fired early)."""
        t0, played = self._clock_start
        due = int((time.perf_counter() - t0) * self.fps_spin.value())
        self._clock_start = (t0, max(played, due))
        return max(0, due - played)

    def _advance(self) -> None:
        self._step()
        self._schedule()

    def _step(self) -> None:
        start, end = self.frame_range
        step = self._frames_due() if self.drop_frames else 1
        if step == 0:
            return
        nxt = self.frame + step
        if nxt > end:
            if not self.loop:
                if self.frame != end:
                    self.set_frame(end)
                    self.frame_changed.emit(end)
                self.set_playing(False)
                return
            nxt = start + (nxt - end - 1) % (end - start + 1)
        self.set_frame(nxt)
        self.frame_changed.emit(nxt)


class TimelineDock(QDockWidget):
    """The timeline in a dock (bottom of the main window by default)."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__("Timeline", parent)
        self.setObjectName("TimelineDock")  # saveState() needs it
        self.timeline = TimelineWidget(self)
        self.setWidget(self.timeline)
        self.setAllowedAreas(
            Qt.DockWidgetArea.BottomDockWidgetArea | Qt.DockWidgetArea.TopDockWidgetArea
        )
