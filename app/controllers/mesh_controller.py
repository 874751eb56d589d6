"""Opening mesh files: read, validate and repair (geometry), then one undoable command."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from PySide6.QtGui import QUndoStack

from app.commands.open_mesh import OpenMeshCommand, RepairMeshCommand
from app.document.document import Document
from geometry.errors import DualPoseError
from geometry.io.gltf_skin import gltf_has_skin, read_gltf_rig
from geometry.io.meshio import open_mesh
from geometry.mesh import TriMesh
from geometry.orientation import Orientation, detect_orientation
from geometry.repair import RepairRecord, repair_mesh
from geometry.rig import Rig

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class LoadedMesh:
    """A mesh as read from a file, with the validation report, the repairs made and the
    character's detected orientation (None: the open command detects it); a skinned glTF also
    brings its own ``rig``, which is part of what the file holds (so the open is one step and
    leaves the scene unmodified)."""

    path: Path
    mesh: TriMesh
    report: Any = None
    repairs: tuple[Any, ...] = ()
    orientation: Orientation | None = None
    rig: Rig | None = None


def read_mesh_file(path: str | Path) -> LoadedMesh:
    """Read, validate and repair a mesh file, and detect which way the character stands
    (in the caller's thread: the window reads big files in a worker).

    Raises
    ------
    geometry.errors.DualPoseError
        With a message naming the file and the problem.
    """
    path = Path(path)
    if path.suffix.lower() in (".glb", ".gltf") and _skinned(path):
        # glTF stands every asset Y up, facing +Z: that is its orientation (no guess)
        mesh, rig = read_gltf_rig(path)
        return LoadedMesh(path, mesh, None, (), Orientation(), rig)
    opened = open_mesh(path, repair=True)
    mesh = opened.mesh
    return LoadedMesh(path, mesh, opened.final_report, tuple(opened.repairs),
                      detect_orientation(mesh.vertices, mesh.faces))


def _skinned(path: Path) -> bool:
    """Whether a glTF has a skin (a file that cannot say is read as a plain mesh, whose reader
    then names what is wrong with it)."""
    try:
        return gltf_has_skin(path)
    except DualPoseError:
        return False


def report_summary(report: Any) -> str:
    """One line about a validation report ('' when there is none)."""
    if report is None:
        return ""
    summary = getattr(report, "summary", None)
    return str(summary() if callable(summary) else summary or "")


def report_problems(report: Any) -> list[str]:
    """The problems a validation report lists (holes, several parts, ...)."""
    if report is None:
        return []
    problems = getattr(report, "problems", None)
    if problems is None:
        return []
    out = problems() if callable(problems) else problems
    return [str(p) for p in out]


class MeshController:
    """Turns "open this file" into an :class:`OpenMeshCommand` on the undo stack.

    Opening is not an edit: right after it the undo stack is at its clean state (the scene is
    what the file holds, nothing is unsaved), and undoing the open is an unsaved change.
    """

    def __init__(self, document: Document, undo_stack: QUndoStack) -> None:
        self.document = document
        self.undo_stack = undo_stack
        #: the project file the open replaces (set by the window's project controller; see
        #: :class:`OpenMeshCommand`)
        self.swap_project: Callable[[Path | None], Path | None] | None = None

    def open_file(self, path: str | Path) -> LoadedMesh:
        """Read ``path`` and make it the document's mesh (one undo step).

        Raises
        ------
        geometry.errors.DualPoseError
            When the file cannot be read; the document is left as it was.
        """
        loaded = read_mesh_file(path)
        self.push(loaded)
        return loaded

    def push(self, loaded: LoadedMesh) -> OpenMeshCommand:
        cmd = OpenMeshCommand(
            self.document,
            loaded.path.resolve(),
            loaded.mesh,
            report=loaded.report,
            repairs=loaded.repairs,
            orientation=loaded.orientation,
            rig=loaded.rig,
            swap_project=self.swap_project,
        )
        self.undo_stack.push(cmd)
        self.undo_stack.setClean()
        logger.info(
            "opened %s: %d vertices, %d faces, %s",
            loaded.path,
            loaded.mesh.n_vertices,
            loaded.mesh.n_faces,
            self.document.state.orientation.label(),
        )
        return cmd

    def repair(self) -> tuple[RepairRecord, ...] | None:
        """Mesh > Repair: the repairs of loading (:func:`geometry.repair.repair_mesh`) on the
        document's mesh, as one undo step.

        Returns the repairs made (``()`` when there was nothing to repair: nothing is pushed),
        or None without a mesh.  A mesh opened from a file was repaired on loading; a rigged
        glTF's, or a project's, may not have been.
        """
        mesh = self.document.state.mesh
        if mesh is None:
            return None
        result = repair_mesh(mesh)
        if not result.records:
            return ()
        self.undo_stack.push(RepairMeshCommand(self.document, result))
        logger.info("repaired the mesh: %s", "; ".join(r.message for r in result.records))
        return result.records
