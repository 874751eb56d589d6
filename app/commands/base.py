"""The undo command every document edit derives from: it keeps the state before and after."""

from __future__ import annotations

from typing import Any

from PySide6.QtGui import QUndoCommand

from app.document.document import Document, DocumentState


class DocumentCommand(QUndoCommand):
    """Replace some fields of the document's state; undo restores the state before.

    The first ``redo()`` (run by ``QUndoStack.push``) applies ``changes`` and remembers the states
    before and after; later redos and undos only swap those immutable states.
    """

    def __init__(self, document: Document, text: str, **changes: Any) -> None:
        super().__init__(text)
        self.document = document
        self.changes = changes
        self.before: DocumentState | None = None
        self.after: DocumentState | None = None

    def redo(self) -> None:
        if self.after is None:
            self.before = self.document.apply(**self.changes)
            self.after = self.document.state
        else:
            self.document.restore(self.after)

    def undo(self) -> None:
        assert self.before is not None, "undo() before redo()"
        self.document.restore(self.before)
