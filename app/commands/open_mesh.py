"""Opening a mesh: one undoable command that replaces the scene's mesh (and what hung on it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.mesh import TriMesh
from geometry.orientation import Orientation, detect_orientation


class OpenMeshCommand(DocumentCommand):
    """Make a freshly read mesh the document's mesh.

    The skeleton, rig, pose and key-poses belong to the previous mesh, so they are cleared; undo
    brings them back with it.  The character's orientation is detected here, once
    (:func:`geometry.orientation.detect_orientation`), unless the caller knows it.
    """

    def __init__(
        self,
        document: Document,
        path: Path | None,
        mesh: TriMesh,
        *,
        report: Any = None,
        repairs: tuple[Any, ...] = (),
        orientation: Orientation | None = None,
    ) -> None:
        if orientation is None:
            orientation = detect_orientation(mesh.vertices, mesh.faces)
        name = path.name if path is not None else (mesh.name or "mesh")
        super().__init__(
            document,
            f"Open {name}",
            source_path=path,
            mesh=mesh,
            report=report,
            repairs=tuple(repairs),
            orientation=orientation,
            skeleton=None,
            rig=None,
            pose=None,
            keys=(),
        )
        self.path = path
