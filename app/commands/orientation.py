"""Correcting which way the character stands: one undoable step per change of up or facing."""

from __future__ import annotations

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.orientation import Orientation


class SetOrientationCommand(DocumentCommand):
    """Make ``orientation`` the character's up axis and facing (View > Up Axis, View > Facing).

    Only the document's orientation changes: a bound rig keeps its joint names (key-poses,
    joint mappings and exported files refer to them); a skeleton not bound yet is named with
    the new orientation when it is bound (:func:`geometry.bones.limb_labels`).
    """

    def __init__(self, document: Document, orientation: Orientation, text: str) -> None:
        super().__init__(document, text, orientation=orientation)
        self.orientation = orientation
