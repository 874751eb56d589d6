"""Opening a mesh: one undoable command that replaces the scene's mesh (and what hung on it)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.mesh import TriMesh


class OpenMeshCommand(DocumentCommand):
    """Make a freshly read mesh the document's mesh.

    The skeleton, rig, pose and key-poses belong to the previous mesh, so they are cleared; undo
    brings them back with it.

    The project file the scene was saved as is replaced too: the new mesh is an untitled scene,
    so that Save asks for a name instead of writing the new character over the old project.
    ``swap_project(path)`` makes ``path`` the project's file and returns the one before
    (:meth:`app.controllers.project_controller.ProjectController.swap_path`).  The file is not
    part of :class:`~app.document.document.DocumentState` (Save changes it without an undo
    step, and undoing an edit must not change where the project is saved), so this command
    carries it: undo gives the old scene back *with* its file — Save then writes the old scene
    where it belongs — and redo takes the file the opened scene had when it was undone (None,
    or the name it was saved as since).
    """

    def __init__(
        self,
        document: Document,
        path: Path | None,
        mesh: TriMesh,
        *,
        report: Any = None,
        repairs: tuple[Any, ...] = (),
        swap_project: Callable[[Path | None], Path | None] | None = None,
    ) -> None:
        name = path.name if path is not None else (mesh.name or "mesh")
        super().__init__(
            document,
            f"Open {name}",
            source_path=path,
            mesh=mesh,
            report=report,
            repairs=tuple(repairs),
            skeleton=None,
            rig=None,
            pose=None,
            keys=(),
        )
        self.path = path
        self._swap_project = swap_project
        self._other_project: Path | None = None  # the project file of the scene not shown

    def redo(self) -> None:
        super().redo()
        self._swap()

    def undo(self) -> None:
        super().undo()
        self._swap()

    def _swap(self) -> None:
        if self._swap_project is not None:
            self._other_project = self._swap_project(self._other_project)
