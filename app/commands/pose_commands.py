"""Undo commands of the posing tools (IK drag, gizmos, pins, mirroring, the pose library), and
what every pose edit shares: X-Mirror and pins (:func:`constrained`).

A drag pushes a :class:`PoseEditCommand` per mouse move with the drag's id; the moves of one drag
merge into one undo step (as :class:`app.commands.rig_commands.RotateBoneCommand` merges a
slider's), and the next drag is a step of its own.
"""

from __future__ import annotations

import itertools

import numpy as np
from PySide6.QtGui import QUndoCommand

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.errors import GeometryError
from geometry.ik import chain_to, hold_pins, pins_from_pose
from geometry.pose_library import PoseLibrary
from geometry.rig import Pose, Rig
from geometry.symmetry import Symmetry, copy_pose_to_other_side, rig_symmetry

_POSE_DRAG_ID = 3003

_drag_serial = itertools.count(1)
#: the symmetry of the last rig asked for (finding it by geometry takes a few milliseconds)
_symmetry_cache: list[tuple[Rig, object, Symmetry]] = []


def new_pose_drag_id() -> int:
    """A fresh id for one drag (pass it to every :class:`PoseEditCommand` of the drag)."""
    return next(_drag_serial)


def symmetry_of(document: Document) -> Symmetry:
    """The left/right pairs of the document's rig (:func:`geometry.symmetry.rig_symmetry`, by
    name or, for an extracted rig, by geometry), cached per rig and orientation."""
    s = document.state
    rig = _rig_of(document)
    for r, o, sym in _symmetry_cache:
        if r is rig and o == s.orientation:
            return sym
    sym = rig_symmetry(rig, orientation=s.orientation)
    _symmetry_cache[:] = [(rig, s.orientation, sym)]
    return sym


def _rig_of(document: Document) -> Rig:
    rig = document.state.rig
    if rig is None:
        raise GeometryError("there is no rig to pose: run Rig > Bind Skin first")
    return rig


def current_pose(document: Document) -> Pose:
    """The document's pose, or the rest pose when it has none for its rig."""
    rig = _rig_of(document)
    pose = document.state.pose
    if pose is None or pose.rotations.shape[0] != rig.n_joints:
        return Pose.identity(rig.n_joints)
    return pose


def turned_joints(before: Pose, after: Pose) -> np.ndarray:
    """Joints whose rotation or bone length factor differs between two poses."""
    return np.flatnonzero(np.any(before.rotations != after.rotations, axis=1)
                          | (before.stretch != after.stretch))


def constrained(document: Document, before: Pose, after: Pose, *, stretch: bool = False) -> Pose:
    """A pose edit (``before`` -> ``after``) with the pose tools' rules applied.

    With X-Mirror on (:attr:`app.document.document.ViewOptions.x_mirror`) every joint the edit
    turned is turned mirrored on its pair too (:func:`geometry.symmetry.copy_pose_to_other_side`).
    Then each pinned joint (:attr:`app.document.document.DocumentState.pins`) is held where it was
    in ``before`` (:func:`geometry.ik.hold_pins`), unless the edit turned a joint of its own
    limb (from :func:`geometry.ik.limb_start` down to the pin: the user is posing that limb).
    ``stretch`` lengthens bones to hold a pin out of reach (Mode > Stretch Limbs).
    """
    rig = _rig_of(document)
    if document.view_options.x_mirror:
        turned = turned_joints(before, after)
        if turned.size:
            after = copy_pose_to_other_side(rig, after, turned, symmetry_of(document))
    pinned = [j for j in document.state.pins if j < rig.n_joints]
    if not pinned:
        return after
    turned = set(turned_joints(before, after).tolist())
    held = [j for j in pinned if not turned.intersection(chain_to(rig, j).tolist())]
    if not held:
        return after
    return hold_pins(rig, after, pins_from_pose(rig, before, held), stretch=stretch)


class PoseEditCommand(DocumentCommand):
    """Set the pose made by a posing tool; the commands of one drag (same ``drag_id``, not 0)
    merge into one undo step."""

    def __init__(self, document: Document, pose: Pose, text: str, *, drag_id: int = 0) -> None:
        rig = _rig_of(document)
        if pose.rotations.shape[0] != rig.n_joints:
            raise GeometryError(f"the pose has {pose.rotations.shape[0]} joints, the rig "
                                f"{rig.n_joints}")
        super().__init__(document, text, pose=pose)
        self.drag_id = int(drag_id)

    def id(self) -> int:
        return _POSE_DRAG_ID if self.drag_id else -1

    def mergeWith(self, other: QUndoCommand) -> bool:
        if (not isinstance(other, PoseEditCommand) or other.after is None
                or other.drag_id != self.drag_id or not self.drag_id):
            return False
        self.after = other.after
        self.changes = other.changes
        return True


class SetPinsCommand(DocumentCommand):
    """Pin or unpin joints: the document's pins become ``pins``."""

    def __init__(self, document: Document, pins: tuple[int, ...] | list[int], text: str) -> None:
        rig = _rig_of(document)
        chosen = tuple(sorted({int(j) for j in pins}))
        if chosen and (chosen[0] < 0 or chosen[-1] >= rig.n_joints):
            raise GeometryError("a pinned joint is outside the rig")
        super().__init__(document, text, pins=chosen)


class SetPoseLibraryCommand(DocumentCommand):
    """Save, replace or delete a named pose: the library becomes ``library``."""

    def __init__(self, document: Document, library: PoseLibrary, text: str) -> None:
        super().__init__(document, text, pose_library=library)
