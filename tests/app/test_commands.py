"""Undo commands: OpenMeshCommand and SetTimelineCommand on one QUndoStack."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtGui import QUndoStack

from app.commands.open_mesh import OpenMeshCommand
from app.commands.timeline import SetTimelineCommand
from app.controllers.mesh_controller import MeshController
from app.document.document import Document
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh


def _tetra(scale: float = 1.0, name: str = "t") -> TriMesh:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * scale
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return TriMesh(v, f, name)


def test_open_mesh_undo_redo_restores_each_document(qapp) -> None:
    doc = Document()
    stack = QUndoStack()
    seen: list[object] = []
    doc.mesh_changed.connect(lambda: seen.append(doc.state.mesh))
    first, second = _tetra(1.0, "a"), _tetra(2.0, "b")
    stack.push(OpenMeshCommand(doc, Path("/x/a.obj"), first, report="rep-a"))
    state_a = doc.state
    stack.push(OpenMeshCommand(doc, Path("/x/b.obj"), second, report="rep-b"))
    assert doc.state.mesh is second and doc.state.source_path == Path("/x/b.obj")
    assert stack.undoText() == "Open b.obj"

    stack.undo()
    assert doc.state is state_a  # the very same immutable state, not a copy
    assert doc.state.report == "rep-a"
    stack.undo()
    assert doc.state.mesh is None and doc.state.source_path is None
    stack.redo()
    stack.redo()
    assert doc.state.mesh is second
    assert seen == [first, second, first, None, first, second]


def test_open_mesh_clears_what_belonged_to_the_previous_mesh(qapp) -> None:
    doc = Document()
    doc.apply(mesh=_tetra(), skeleton="old-skeleton", keys=((1, "k"),))
    stack = QUndoStack()
    stack.push(OpenMeshCommand(doc, None, _tetra(3.0)))
    assert doc.state.skeleton is None and doc.state.keys == ()
    stack.undo()
    assert doc.state.skeleton == "old-skeleton" and doc.state.keys == ((1, "k"),)


def test_controller_error_keeps_the_document_and_the_stack(qapp, tmp_path: Path) -> None:
    doc = Document()
    stack = QUndoStack()
    ctl = MeshController(doc, stack)
    good = tmp_path / "good.obj"
    good.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    ctl.open_file(good)
    before = doc.state
    bad = tmp_path / "bad.obj"
    bad.write_bytes(b"\x00\xff garbage \x13" * 10)
    with pytest.raises(DualPoseError, match=r"bad\.obj"):
        ctl.open_file(bad)
    assert doc.state is before
    assert stack.count() == 1
    assert doc.state.mesh.n_faces == 4 and doc.state.source_path == good.resolve()


def test_timeline_edits_merge_into_one_undo_step(qapp) -> None:
    doc = Document()
    stack = QUndoStack()
    original = doc.state.timeline
    stack.push(SetTimelineCommand(doc, end=100))
    stack.push(SetTimelineCommand(doc, end=90))
    stack.push(SetTimelineCommand(doc, start=5))
    assert stack.count() == 1
    assert (doc.state.timeline.start, doc.state.timeline.end) == (5, 90)
    stack.undo()
    assert doc.state.timeline is original
    stack.redo()
    assert (doc.state.timeline.start, doc.state.timeline.end) == (5, 90)


def test_timeline_range_clamps_the_current_frame(qapp) -> None:
    from dataclasses import replace

    doc = Document()
    doc.apply(timeline=replace(doc.state.timeline, current=110))
    stack = QUndoStack()
    stack.push(SetTimelineCommand(doc, end=50))
    assert doc.state.timeline.current == 50
