"""Undo commands of sketch posing: one stroke poses one limb (or chain); its depth stroke merges.

The new pose is computed by the controller (so a geometry error surfaces before anything is
pushed); the command applies it through :class:`app.commands.base.DocumentCommand`.  A view-plane
stroke and the ground-plane stroke that sets its depth are one user edit, so the second command
(same ``stroke_id``, ``depth=True``) merges into the first: one Ctrl+Z undoes both.
:class:`ResetStretchCommand` undoes what the Stretch Limbs toggle did to the bone lengths.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from PySide6.QtGui import QUndoCommand

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.errors import GeometryError
from geometry.rig import Pose

_SKETCH_POSE_ID = 5001

_stroke_serial = itertools.count(1)


def new_stroke_id() -> int:
    """A fresh id for one view-plane stroke (its depth stroke reuses it)."""
    return next(_stroke_serial)


class SketchPoseCommand(DocumentCommand):
    """Set the pose drawn by a stroke.

    Parameters
    ----------
    document : Document
    pose : Pose
        The pose after the stroke (all joints).
    limb : str
        Name shown in the undo menu (the first joint of the posed chain).
    stroke_id : int
        From :func:`new_stroke_id`; a depth stroke passes the id of its view-plane stroke.
    depth : bool
        This is the ground-plane stroke of ``stroke_id``: it merges into that stroke's command.
    """

    def __init__(
        self, document: Document, pose: Pose, *, limb: str, stroke_id: int, depth: bool = False
    ) -> None:
        rig = document.state.rig
        if rig is None or pose.rotations.shape[0] != rig.n_joints:
            raise GeometryError("sketching needs a rig: bind the skin (Rig > Bind Skin) first")
        text = f"Sketch depth of {limb}" if depth else f"Sketch {limb}"
        super().__init__(document, text, pose=pose)
        self.pose = pose
        self.stroke_id = int(stroke_id)
        self.depth = bool(depth)
        self.limb = limb

    def id(self) -> int:
        return _SKETCH_POSE_ID

    def mergeWith(self, other: QUndoCommand) -> bool:
        if (
            not isinstance(other, SketchPoseCommand)
            or not other.depth
            or other.stroke_id != self.stroke_id
            or other.after is None
        ):
            return False
        self.after = other.after
        self.changes = other.changes
        self.pose = other.pose
        self.setText(f"Sketch {self.limb} (with depth)")
        return True


class ResetStretchCommand(DocumentCommand):
    """Give bones their rest lengths back (length factor 1), keeping every rotation.

    Parameters
    ----------
    document : Document
    joints : sequence of int, optional
        Joints whose factor is reset (a limb); default all.
    limb : str
        Name shown in the undo menu when ``joints`` is given.

    Raises
    ------
    GeometryError
        Without a rig, or when nothing is stretched (so no empty step lands on the undo stack).
    """

    def __init__(
        self, document: Document, joints: Sequence[int] | None = None, *, limb: str = ""
    ) -> None:
        rig = document.state.rig
        if rig is None:
            raise GeometryError("there is no rig to reset: bind the skin (Rig > Bind Skin) first")
        pose = document.state.pose
        if pose is None or pose.rotations.shape[0] != rig.n_joints:
            pose = Pose.identity(rig.n_joints)
        idx = None if joints is None else [int(j) for j in joints]
        chosen = pose.stretch if idx is None else pose.stretch[idx]
        if np.all(chosen == 1.0):
            where = f"{limb} is" if idx is not None and limb else "no bone is"
            raise GeometryError(f"{where} stretched: there is nothing to reset")
        text = f"Reset stretch of {limb}" if idx is not None and limb else "Reset stretch"
        super().__init__(document, text, pose=pose.with_stretch(1.0, joints=idx))
