"""Undo commands of the rig stage: skeleton extraction and editing, skin binding, FK posing.

Each command computes its new value in ``__init__`` (so a geometry error surfaces before anything
is pushed and the document stays as it was) and applies it in ``redo()`` through
:class:`app.commands.base.DocumentCommand`, which keeps the states before and after.

A skeleton edit makes a bound rig stale (its bones were sampled from the old linkages), so every
command that sets the skeleton clears the rig, its pose, the key-poses made with it and the pins;
undo brings them back.  An FK rotation keeps the pinned joints in place and, with X-Mirror on,
turns the joint's pair too (:func:`app.commands.pose_commands.constrained`).
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
from PySide6.QtGui import QUndoCommand

from app.commands.base import DocumentCommand
from app.commands.pose_commands import constrained
from app.document.document import Actions, Document
from geometry.deform import Method
from geometry.mesh import TriMesh
from geometry.orientation import Orientation
from geometry.rig import Pose, Rig
from geometry.skeleton import (
    Skeleton,
    delete_linkage,
    delete_node,
    merge_nodes,
    move_node,
    set_root,
    split_linkage,
)
from geometry.types import FloatArray

_MOVE_NODE_ID = 3001
_ROTATE_BONE_ID = 3002

#: drags get a serial number: moves of one drag merge, the next drag of the same node does not
_drag_serial = itertools.count(1)


def new_drag_id() -> int:
    """A fresh id for one mouse drag (pass it to every :class:`MoveNodeCommand` of the drag)."""
    return next(_drag_serial)


class SetSkeletonCommand(DocumentCommand):
    """Make ``skeleton`` the document's skeleton; the rig built on the old one is cleared."""

    def __init__(self, document: Document, skeleton: Skeleton | None, text: str) -> None:
        super().__init__(document, text, skeleton=skeleton, rig=None, pose=None, keys=(),
                         pins=())
        self.skeleton = skeleton


class ExtractSkeletonCommand(SetSkeletonCommand):
    """The result of Rig > Extract Skeleton."""

    def __init__(self, document: Document, skeleton: Skeleton) -> None:
        super().__init__(document, skeleton, "Extract skeleton")


def _current_skeleton(document: Document) -> Skeleton:
    sk = document.state.skeleton
    if sk is None:
        from geometry.errors import GeometryError

        raise GeometryError("there is no skeleton to edit: run Rig > Extract Skeleton first")
    return sk


class MoveNodeCommand(SetSkeletonCommand):
    """Move one node (its linkages bend along).  Moves of one drag merge into one undo step."""

    def __init__(
        self, document: Document, node: int, position: FloatArray, *, drag_id: int = 0
    ) -> None:
        sk = move_node(_current_skeleton(document), node, position)
        super().__init__(document, sk, f"Move node {node}")
        self.node = int(node)
        self.drag_id = int(drag_id)

    def id(self) -> int:
        return _MOVE_NODE_ID

    def mergeWith(self, other: QUndoCommand) -> bool:
        if (
            not isinstance(other, MoveNodeCommand)
            or other.after is None
            or other.node != self.node
            or other.drag_id != self.drag_id
            or self.drag_id == 0
        ):
            return False
        self.after = other.after
        self.changes = other.changes
        self.skeleton = other.skeleton
        return True


class DeleteNodeCommand(SetSkeletonCommand):
    def __init__(self, document: Document, node: int) -> None:
        super().__init__(
            document, delete_node(_current_skeleton(document), node), f"Delete node {node}"
        )


class DeleteLinkCommand(SetSkeletonCommand):
    def __init__(self, document: Document, linkage: int) -> None:
        super().__init__(
            document, delete_linkage(_current_skeleton(document), linkage),
            f"Delete link {linkage}",
        )


class MergeNodesCommand(SetSkeletonCommand):
    def __init__(self, document: Document, keep: int, other: int) -> None:
        super().__init__(
            document, merge_nodes(_current_skeleton(document), keep, other),
            f"Merge nodes {keep} and {other}",
        )


class SplitLinkCommand(SetSkeletonCommand):
    def __init__(self, document: Document, linkage: int, param: float = 0.5) -> None:
        super().__init__(
            document, split_linkage(_current_skeleton(document), linkage, float(param)),
            f"Split link {linkage}",
        )


class SetRootCommand(SetSkeletonCommand):
    """Re-root the skeleton (the rig's hierarchy hangs from the root, so a bound rig is stale)."""

    def __init__(self, document: Document, node: int) -> None:
        super().__init__(
            document, set_root(_current_skeleton(document), node), f"Set root to node {node}"
        )


#: the deformation a character shows once first bound: the paper's (the Deformation dock
#: prepares it in the background and shows LBS meanwhile)
BOUND_METHOD = Method.DUAL_RESOLUTION


class BindSkinCommand(DocumentCommand):
    """Store a bound rig; the pose starts at rest and old key-poses and actions (of another rig)
    go.  The first binding (no rig before) of a document still on the default LBS turns it to
    :data:`BOUND_METHOD`; another method chosen before it, any chosen after it and that of a
    bound project are kept (a re-binding keeps the method)."""

    def __init__(self, document: Document, rig: Rig, text: str = "Bind skin") -> None:
        s = document.state
        changes = {}
        if s.rig is None and s.smoothing.method is Method.LBS:
            changes["smoothing"] = replace(s.smoothing, method=BOUND_METHOD)
        super().__init__(document, text, rig=rig, pose=Pose.identity(rig.n_joints), keys=(),
                         timing=(), actions=Actions(), pins=(), **changes)
        self.rig = rig


class ImportRigCommand(DocumentCommand):
    """A rigged character from a file: its mesh, its own rig and weights (no extracted skeleton).

    glTF stands every asset Y up, facing +Z, so that is its orientation (no guess).
    """

    def __init__(self, document: Document, path: Path, mesh: TriMesh, rig: Rig) -> None:
        super().__init__(
            document,
            f"Import rigged {path.name}",
            source_path=path,
            mesh=mesh,
            report=None,
            repairs=(),
            orientation=Orientation(),
            skeleton=None,
            rig=rig,
            pose=Pose.identity(rig.n_joints),
            keys=(),
            pins=(),
            timing=(),
            actions=Actions(),
        )


class RotateBoneCommand(DocumentCommand):
    """Set one joint's local rotation (FK); consecutive rotations of the same joint merge."""

    def __init__(
        self, document: Document, joint: int, quat: FloatArray, *, merge: bool = True
    ) -> None:
        rig = document.state.rig
        if rig is None:
            from geometry.errors import GeometryError

            raise GeometryError("there is no rig to pose: run Rig > Bind Skin first")
        pose = document.state.pose or Pose.identity(rig.n_joints)
        new = pose.with_rotation(int(joint), np.asarray(quat, dtype=np.float64))
        new = constrained(document, pose, new)  # X-Mirror, pins
        super().__init__(document, f"Rotate {rig.names[int(joint)]}", pose=new)
        self.joint = int(joint)
        self.merge = bool(merge)

    def id(self) -> int:
        # a typed angle (merge=False) is an undo step of its own
        return _ROTATE_BONE_ID if self.merge else -1

    def mergeWith(self, other: QUndoCommand) -> bool:
        if not isinstance(other, RotateBoneCommand) or other.after is None or not other.merge:
            return False
        if other.joint != self.joint:
            return False
        self.after = other.after
        self.changes = other.changes
        return True


class ResetPoseCommand(DocumentCommand):
    def __init__(self, document: Document) -> None:
        rig = document.state.rig
        n = 0 if rig is None else rig.n_joints
        super().__init__(document, "Reset pose", pose=None if rig is None else Pose.identity(n))
