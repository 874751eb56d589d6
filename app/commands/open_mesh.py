"""Mesh edits: opening a mesh (it replaces the scene's mesh and what hung on it), repairing it."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from app.commands.base import DocumentCommand
from app.document.document import Document
from geometry.mesh import TriMesh
from geometry.orientation import Orientation, detect_orientation
from geometry.repair import RepairResult, remap_vertex_weights
from geometry.validate import validate_mesh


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
