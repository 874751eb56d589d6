"""One QUndoCommand per user edit, acting on the document only."""
