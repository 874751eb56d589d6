"""Rig-stage undo commands on a Document and QUndoStack: skeleton edits, merged drags, binding,
FK rotations, import; each does and undoes to the very same states."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from PySide6.QtGui import QUndoStack
from scipy.spatial.transform import Rotation

from app.commands.rig_commands import (
    BindSkinCommand,
    DeleteLinkCommand,
    DeleteNodeCommand,
    ExtractSkeletonCommand,
    ImportRigCommand,
    MergeNodesCommand,
    MoveNodeCommand,
    ResetPoseCommand,
    RotateBoneCommand,
    SetRootCommand,
    SplitLinkCommand,
    new_drag_id,
)
from app.document.document import Document, DocumentState
from geometry.errors import GeometryError
from geometry.mesh import TriMesh
from geometry.rig import Pose, Rig, frames_from_positions
from geometry.skeleton import Linkage, NodeKind, Skeleton


def _plus() -> Skeleton:
    """A plus sign: centre joint 0, four ends; one connection node 5 on the right arm."""
    nodes = np.array([[0, 0, 0], [-2, 0, 0], [0, 2, 0], [0, -2, 0], [2, 0, 0], [1, 0, 0]], float)
    kinds = [NodeKind.JOINT, NodeKind.END, NodeKind.END, NodeKind.END, NodeKind.END,
             NodeKind.CONNECTION]

    def link(a: int, b: int) -> Linkage:
        return Linkage(a, b, np.linspace(nodes[a], nodes[b], 5))

    links = (link(0, 1), link(0, 2), link(0, 3), link(0, 5), link(5, 4))
    return Skeleton(nodes, kinds, links, 0)


def _tetra() -> TriMesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    return TriMesh(v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]), "t")


def _chain_rig() -> Rig:
    """Three joints along +x, weights: vertex 0 on joint 0, vertex 1 on joint 1."""
    frames = frames_from_positions(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float))
    w = sp.csr_array(np.array([[1, 0, 0], [0, 1, 0], [0, 1, 0], [1, 0, 0]], float))
    return Rig(("a", "b", "c"), np.array([-1, 0, 1]), frames, w)


@pytest.fixture
def doc_with_skeleton(qapp) -> tuple[Document, QUndoStack, DocumentState]:
    rig = _chain_rig()
    doc = Document(DocumentState(mesh=_tetra(), rig=rig, pose=Pose.identity(3)))
    stack = QUndoStack()
    stack.push(ExtractSkeletonCommand(doc, _plus()))
    return doc, stack, doc.state


def test_extract_sets_the_skeleton_clears_the_stale_rig_and_undoes(qapp) -> None:
    rig = _chain_rig()
    doc = Document(DocumentState(mesh=_tetra(), rig=rig, pose=Pose.identity(3)))
    before = doc.state
    stack = QUndoStack()
    sk = _plus()
    stack.push(ExtractSkeletonCommand(doc, sk))
    assert doc.state.skeleton is sk and doc.state.rig is None and doc.state.pose is None
    stack.undo()
    assert doc.state is before and doc.state.rig is rig
    stack.redo()
    assert doc.state.skeleton is sk


def test_drag_moves_merge_into_one_step_per_drag(doc_with_skeleton) -> None:
    doc, stack, start = doc_with_skeleton
    drag = new_drag_id()
    for x in (2.2, 2.4, 2.6):
        stack.push(MoveNodeCommand(doc, 4, [x, 0.5, 0.0], drag_id=drag))
    assert stack.count() == 2  # extraction + one merged move
    np.testing.assert_allclose(doc.state.skeleton.nodes[4], [2.6, 0.5, 0.0])
    # the linkage ending at node 4 ends there too; its start (node 5) stays
    lk = doc.state.skeleton.linkages[4]
    np.testing.assert_allclose(lk.points[-1], [2.6, 0.5, 0.0])
    np.testing.assert_allclose(lk.points[0], [1.0, 0.0, 0.0])
    # a second drag of the same node is a second step
    stack.push(MoveNodeCommand(doc, 4, [3.0, 0.0, 0.0], drag_id=new_drag_id()))
    assert stack.count() == 3
    stack.undo()
    np.testing.assert_allclose(doc.state.skeleton.nodes[4], [2.6, 0.5, 0.0])
    stack.undo()
    assert doc.state is start
    np.testing.assert_allclose(doc.state.skeleton.nodes[4], [2.0, 0.0, 0.0])


def test_delete_node_dissolves_a_connection_and_undoes(doc_with_skeleton) -> None:
    doc, stack, start = doc_with_skeleton
    stack.push(DeleteNodeCommand(doc, 5))
    sk = doc.state.skeleton
    assert sk.n_nodes == 5 and len(sk.linkages) == 4
    # the two halves of the right arm became one linkage from the centre to the tip
    ends = {tuple(sorted((lk.start, lk.end))) for lk in sk.linkages}
    tip = int(np.flatnonzero(np.all(np.isclose(sk.nodes, [2, 0, 0]), axis=1))[0])
    assert (0, tip) in ends
    stack.undo()
    assert doc.state is start and doc.state.skeleton.n_nodes == 6


def test_delete_end_node_removes_its_link(doc_with_skeleton) -> None:
    doc, stack, start = doc_with_skeleton
    stack.push(DeleteNodeCommand(doc, 2))
    sk = doc.state.skeleton
    assert sk.n_nodes == 5 and len(sk.linkages) == 4
    assert not np.any(np.all(np.isclose(sk.nodes, [0, 2, 0]), axis=1))
    # three links left at the centre: still a joint
    assert sk.kinds[sk.root] == NodeKind.JOINT
    stack.undo()
    assert doc.state is start


def test_delete_link_merge_split_and_root_each_undo(doc_with_skeleton) -> None:
    doc, stack, start = doc_with_skeleton
    stack.push(DeleteLinkCommand(doc, 1))  # centre -> top end
    assert len(doc.state.skeleton.linkages) == 4 and doc.state.skeleton.n_nodes == 5
    stack.undo()
    assert doc.state is start

    stack.push(MergeNodesCommand(doc, 5, 4))  # connection and tip of the right arm
    sk = doc.state.skeleton
    assert sk.n_nodes == 5 and len(sk.linkages) == 4
    np.testing.assert_allclose(sk.nodes[4], [1.5, 0.0, 0.0])  # node 5 -> index 4, midpoint
    assert sk.kinds[4] == NodeKind.END
    stack.undo()
    assert doc.state is start

    stack.push(SplitLinkCommand(doc, 0, 0.25))  # left arm at a quarter
    sk = doc.state.skeleton
    assert sk.n_nodes == 7 and len(sk.linkages) == 6
    np.testing.assert_allclose(sk.nodes[6], [-0.5, 0.0, 0.0])
    assert sk.kinds[6] == NodeKind.JOINT
    stack.undo()
    assert doc.state is start

    stack.push(SetRootCommand(doc, 2))
    assert doc.state.skeleton.root == 2
    stack.undo()
    assert doc.state.skeleton.root == 0 and doc.state is start


def test_invalid_edits_raise_before_anything_is_pushed(doc_with_skeleton) -> None:
    doc, stack, start = doc_with_skeleton
    with pytest.raises(GeometryError, match="does not exist"):
        DeleteNodeCommand(doc, 42)
    with pytest.raises(GeometryError, match="itself"):
        MergeNodesCommand(doc, 1, 1)
    with pytest.raises(GeometryError, match="strictly between"):
        SplitLinkCommand(doc, 0, 1.0)
    assert doc.state is start and stack.count() == 1
    empty = Document()
    with pytest.raises(GeometryError, match="Extract Skeleton"):
        DeleteNodeCommand(empty, 0)
    with pytest.raises(GeometryError, match="Bind Skin"):
        RotateBoneCommand(empty, 0, [0, 0, 0, 1])


def test_bind_and_import_set_rig_and_rest_pose_and_undo(qapp, tmp_path: Path) -> None:
    doc = Document(DocumentState(mesh=_tetra(), skeleton=_plus()))
    stack = QUndoStack()
    before = doc.state
    rig = _chain_rig()
    stack.push(BindSkinCommand(doc, rig))
    assert doc.state.rig is rig and doc.state.skeleton is before.skeleton
    assert doc.state.pose.equals(Pose.identity(3))
    mesh2 = TriMesh(_tetra().vertices * 2.0, _tetra().faces, "big")
    stack.push(ImportRigCommand(doc, tmp_path / "x.glb", mesh2, rig))
    assert doc.state.mesh is mesh2 and doc.state.skeleton is None
    assert doc.state.source_path == tmp_path / "x.glb" and stack.undoText() == "Import rigged x.glb"
    stack.undo()
    stack.undo()
    assert doc.state is before


def test_rotations_of_one_bone_merge_and_of_another_do_not(qapp) -> None:
    rig = _chain_rig()
    doc = Document(DocumentState(mesh=_tetra(), rig=rig, pose=Pose.identity(3)))
    stack = QUndoStack()
    start = doc.state
    for k in (1, 2, 3):
        q = Rotation.from_euler("z", 10 * k, degrees=True).as_quat()
        stack.push(RotateBoneCommand(doc, 1, q))
    assert stack.count() == 1
    angle = Rotation.from_quat(doc.state.pose.rotations[1]).magnitude()
    assert angle == pytest.approx(np.radians(30))
    stack.push(RotateBoneCommand(doc, 0, Rotation.from_euler("z", 5, degrees=True).as_quat()))
    assert stack.count() == 2
    stack.push(ResetPoseCommand(doc))
    assert doc.state.pose.equals(Pose.identity(3))
    stack.undo()
    stack.undo()
    stack.undo()
    assert doc.state is start
