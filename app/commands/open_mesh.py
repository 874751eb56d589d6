"""Opening a mesh: one undoable command that replaces the scene's mesh (and what hung on it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.mesh import TriMesh


class OpenMeshCommand(DocumentCommand):
    """Make a freshly read mesh the document's mesh.

    The skeleton, rig, pose and key-poses belong to the previous mesh, so they are cleared; undo
    brings them back with it.
    """

    def __init__(
        self,
        document: Document,
        path: Path | None,
        mesh: TriMesh,
        *,
        report: Any = None,
        repairs: tuple[Any, ...] = (),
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
