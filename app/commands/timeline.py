"""Edits of the frame range and rate (the current frame is navigation, not an edit)."""

from __future__ import annotations

from dataclasses import replace

from PySide6.QtGui import QUndoCommand

from app.commands.base import DocumentCommand
from app.document.document import Document

_TIMELINE_ID = 1001


class SetTimelineCommand(DocumentCommand):
    """Change start/end frame or fps; consecutive changes (spin box clicks) merge into one."""

    def __init__(
        self,
        document: Document,
        *,
        start: int | None = None,
        end: int | None = None,
        fps: float | None = None,
    ) -> None:
        t = document.state.timeline
        new = replace(
            t,
            start=t.start if start is None else int(start),
            end=t.end if end is None else int(end),
            fps=t.fps if fps is None else float(fps),
        )
        new = replace(new, current=min(max(new.current, new.start), new.end))
        super().__init__(document, "Change frame range", timeline=new)

    def id(self) -> int:
        return _TIMELINE_ID

    def mergeWith(self, other: QUndoCommand) -> bool:
        if not isinstance(other, SetTimelineCommand) or other.after is None:
            return False
        self.after = other.after
        self.changes = other.changes
        return True
