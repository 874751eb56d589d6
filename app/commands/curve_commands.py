"""Undo commands of the animation editors: a graph-editor gesture that shapes timing curves,
a dope-sheet gesture that moves, scales, duplicates or deletes key-poses, a trail point dragged
or a root path drawn.

Each sets the fields :mod:`app.core.curve_edits` computes (``keys``, ``timing``, ``pose``) as
one undo step and puts back only those on undo, as the key commands do
(``app/commands/key_commands.py``).
"""

from __future__ import annotations

from typing import Any

from app.commands.key_commands import FieldsCommand
from app.document.document import Document


class AnimationEditCommand(FieldsCommand):
    """One editor gesture: the fields it changes (``keys``, ``timing``, ``pose``)."""

    def __init__(self, document: Document, text: str, fields: dict[str, Any]) -> None:
        super().__init__(document, text, **fields)
