"""Mesh edits: opening a mesh (it replaces the scene's mesh and what hung on it), repairing it."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from app.commands.base import DocumentCommand
from app.document.document import Actions, Document
from geometry.mesh import TriMesh
from geometry.orientation import Orientation, detect_orientation
from geometry.repair import RepairResult, remap_vertex_weights
from geometry.rig import Pose, Rig
from geometry.validate import validate_mesh


class OpenMeshCommand(DocumentCommand):
    """Make a freshly read mesh the document's mesh.

    The skeleton, rig, pose, key-poses, actions and pins belong to the previous mesh, so they
    are cleared (a skinned glTF's own ``rig`` takes the rig's place, in its rest pose); undo
    brings them back with it.  The character's orientation is detected here, once
    (:func:`geometry.orientation.detect_orientation`), unless the caller knows it.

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
        orientation: Orientation | None = None,
        rig: Rig | None = None,
        swap_project: Callable[[Path | None], Path | None] | None = None,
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
            rig=rig,
            pose=None if rig is None else Pose.identity(rig.n_joints),
            keys=(),
            timing=(),
            actions=Actions(),
            pins=(),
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


class RepairMeshCommand(DocumentCommand):
    """Make a repaired copy of the document's mesh its mesh (Mesh > Repair).

    What is indexed by vertex goes with it through :attr:`RepairResult.vertex_map`: the rig's
    skin weights (:func:`geometry.repair.remap_vertex_weights`) and the smoothing region's
    selection; the skeleton, pose and keys do not depend on the vertices and stay.  The new
    mesh gets its own validation report, and its records join the document's repairs.
    """

    def __init__(self, document: Document, result: RepairResult) -> None:
        s = document.state
        changes: dict[str, Any] = {
            "mesh": result.mesh,
            "report": validate_mesh(result.mesh),
            "repairs": (*s.repairs, *result.records),
        }
        vmap = np.asarray(result.vertex_map)
        if s.rig is not None and s.rig.weights is not None:
            changes["rig"] = s.rig.with_weights(
                remap_vertex_weights(s.rig.weights, vmap, result.mesh.faces))
        if s.smoothing.selection:
            kept = vmap[np.asarray(s.smoothing.selection, dtype=np.int64)]
            selection = tuple(int(v) for v in np.unique(kept[kept >= 0]))
            changes["smoothing"] = dataclasses.replace(s.smoothing, selection=selection)
        super().__init__(document, "Repair mesh", **changes)
        self.records = result.records
