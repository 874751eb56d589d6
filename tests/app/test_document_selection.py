"""The selection and the view options: navigation beside the document state, not edits."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtGui import QUndoStack

from app.commands.open_mesh import OpenMeshCommand
from app.commands.rig_commands import ExtractSkeletonCommand
from app.document.document import Document, DocumentState, Selection, ViewOptions
from tests.app.test_rig_commands import _plus, _tetra


def _recorder(doc: Document) -> list[str]:
    seen: list[str] = []
    for name in ("mesh_changed", "skeleton_changed", "selection_changed",
                 "view_options_changed", "changed"):
        getattr(doc, name).connect(lambda name=name: seen.append(name))
    return seen


def test_selecting_and_view_options_make_no_edit() -> None:
    doc = Document(DocumentState(mesh=_tetra()))
    doc.restore(DocumentState(mesh=doc.state.mesh, skeleton=_plus()))
    stack = QUndoStack()
    state = doc.state
    seen = _recorder(doc)
    doc.select(nodes=(1, 2), vertices=(3,))
    doc.set_view_options(xray=False, weights=True)
    assert seen == ["selection_changed", "view_options_changed"]  # no `changed`
    assert doc.state is state and stack.count() == 0 and stack.isClean()
    assert doc.selection == Selection(nodes=(1, 2), vertices=(3,))
    assert doc.view_options == ViewOptions(xray=False, weights=True)
    doc.select(nodes=(1, 2))  # the same again: no signal
    doc.set_view_options(xray=False)
    assert seen == ["selection_changed", "view_options_changed"]


def test_undo_keeps_the_selection_and_a_new_mesh_empties_it() -> None:
    mesh = _tetra()
    doc = Document(DocumentState(mesh=mesh))
    stack = QUndoStack()
    sk = _plus()
    stack.push(ExtractSkeletonCommand(doc, sk))
    doc.select(nodes=(sk.n_nodes - 1, 0), vertices=(2,))
    doc.set_view_options(edit_skeleton=True)
    stack.undo()  # no skeleton: its nodes go, the vertex stays, the view options stay
    assert doc.selection == Selection(vertices=(2,))
    assert doc.view_options.edit_skeleton
    stack.redo()
    doc.select(nodes=(0,))
    seen = _recorder(doc)
    stack.push(OpenMeshCommand(doc, Path("/x/b.obj"), _tetra()))  # another mesh (as loading)
    assert doc.selection == Selection()
    assert seen == ["mesh_changed", "skeleton_changed", "selection_changed", "changed"]
    doc.restore(DocumentState())  # what loading a project does
    assert doc.selection == Selection() and doc.view_options.edit_skeleton


def test_a_selection_past_the_state_is_dropped() -> None:
    doc = Document(DocumentState(mesh=_tetra()))
    doc.select(joints=(0,), nodes=(5,), link=0, vertices=(9, 1))
    assert doc.selection == Selection(vertices=(1,))  # no rig, no skeleton, 4 vertices
    assert Selection(joints=(3, 1)).active_joint == 3 and Selection().active_joint is None
