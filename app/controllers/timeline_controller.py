"""Keeps the timeline dock and the document's timeline in step."""

from __future__ import annotations

import logging
from dataclasses import replace

from PySide6.QtGui import QUndoStack

from app.commands.timeline import SetTimelineCommand
from app.document.document import Document
from widgets.timeline import TimelineWidget

logger = logging.getLogger(__name__)


class TimelineController:
    """Widget intents -> document; document changes -> widget.

    Moving the current frame (scrubbing, playback) is navigation: it updates the document without
    an undo step.  Changing the frame range or rate is an edit: one (merging) undo command.
    """

    def __init__(self, document: Document, widget: TimelineWidget, undo_stack: QUndoStack) -> None:
        self.document = document
        self.widget = widget
        self.undo_stack = undo_stack
        widget.frame_changed.connect(self._on_frame)
        widget.range_changed.connect(self._on_range)
        widget.fps_changed.connect(self._on_fps)
        document.timeline_changed.connect(self.sync)
        document.keys_changed.connect(self.sync)
        self.sync()

    def disconnect(self) -> None:
        self.document.timeline_changed.disconnect(self.sync)
        self.document.keys_changed.disconnect(self.sync)

    def sync(self) -> None:
        t = self.document.state.timeline
        self.widget.set_range(t.start, t.end)
        self.widget.set_frame(t.current)
        self.widget.set_fps(t.fps)
        self.widget.loop = t.loop
        self.widget.set_keys(self.document.state.key_frames())

    def _on_frame(self, frame: int) -> None:
        t = self.document.state.timeline
        if frame != t.current:
            self.document.apply(timeline=replace(t, current=int(frame)))

    def _on_range(self, start: int, end: int) -> None:
        t = self.document.state.timeline
        if (start, end) != (t.start, t.end):
            self.undo_stack.push(SetTimelineCommand(self.document, start=start, end=end))

    def _on_fps(self, fps: float) -> None:
        if fps != self.document.state.timeline.fps:
            self.undo_stack.push(SetTimelineCommand(self.document, fps=fps))
