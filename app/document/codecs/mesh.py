"""The loaded mesh in a project: its file's path, the triangles, the validation report and the
repairs made on load."""

from __future__ import annotations

import logging
import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from app.document.codecs.base import (
    MAX_COORDINATE,
    Codec,
    Reader,
    Writer,
    integer,
    obj,
    text,
)
from app.document.document import DocumentState
from geometry.mesh import TriMesh
from geometry.repair import RepairRecord
from geometry.validate import ValidationReport

logger = logging.getLogger(__name__)

#: vertices and faces of the mesh (a 3D scan of 20 million vertices still loads)
MAX_VERTICES = 20_000_000
MAX_FACES = 2 * MAX_VERTICES


def vertex_limit(mesh: TriMesh | None) -> int:
    """How many rows a per-vertex array of a project with ``mesh`` may have."""
    return MAX_VERTICES if mesh is None else mesh.n_vertices


def _encode_source_path(path: Path | None, w: Writer) -> str | None:
    return None if path is None else str(path)


def _decode_source_path(r: Reader, d: Any, loaded: DocumentState) -> Path | None:
    if d is not None and not isinstance(d, str):
        raise r.fail("'source_path' must be a string or null")
    return None if d is None else Path(d)


def _encode_mesh(mesh: TriMesh | None, w: Writer) -> dict[str, Any] | None:
    if mesh is None:
        return None
    return {"name": mesh.name, "vertices": w.array("mesh_vertices", mesh.vertices),
            "faces": w.array("mesh_faces", mesh.faces)}


def _decode_mesh(r: Reader, d: Any, loaded: DocumentState) -> TriMesh | None:
    if d is None:
        return None
    md = obj(r, d, "mesh")
    v = r.array(md.get("vertices"), "mesh vertices", "f", (None, 3), MAX_VERTICES)
    f = r.array(md.get("faces"), "mesh faces", "i", (None, 3), MAX_FACES)
    if v.shape[0] < 3 or np.any(np.abs(v) > MAX_COORDINATE):
        raise r.fail(f"mesh vertices: a mesh needs at least 3 vertices within "
                     f"{MAX_COORDINATE:g} of the origin (got {v.shape[0]})")
    if f.shape[0] == 0:
        raise r.fail("mesh faces: the mesh has no face")
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise r.fail("mesh faces refer to vertices that do not exist")
    return TriMesh(v, f, text(r, md.get("name", ""), "mesh.name"))


def _encode_report(report: Any, w: Writer) -> dict[str, Any] | None:
    if report is None:
        return None
    if hasattr(report, "__dataclass_fields__"):
        d = asdict(report)
        # JSON has no NaN/inf; a report of a broken mesh may hold them (as "not defined").
        return {k: _finite_or_none(list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
    logger.warning("project: a report of type %s is not stored", type(report).__name__)
    return None


def _finite_or_none(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, list):
        return [_finite_or_none(x) for x in v]
    return v


def _decode_report(r: Reader, d: Any, loaded: DocumentState) -> ValidationReport | None:
    if d is None:
        return None
    rd = obj(r, d, "report")
    try:
        return ValidationReport(**{k: tuple(v) if isinstance(v, list) else v
                                   for k, v in rd.items()})
    except TypeError:
        # The report is derived data; a file from another version may list other fields.
        logger.warning("project: the stored mesh report does not fit this version; dropped")
        return None


def _encode_repairs(repairs: tuple[Any, ...], w: Writer) -> list[dict[str, Any]]:
    out = []
    for rec in repairs:
        if hasattr(rec, "__dataclass_fields__"):
            d = asdict(rec)
        elif isinstance(rec, dict):
            d = dict(rec)
        else:
            d = {"message": str(rec)}
        out.append({k: v for k, v in d.items() if isinstance(v, (str, int, float, bool))})
    return out


def _decode_repairs(r: Reader, d: Any, loaded: DocumentState) -> tuple[RepairRecord, ...]:
    if not isinstance(d, list):
        raise r.fail("'repairs' must be a list")
    return tuple(_repair(r, x) for x in d)


def _repair(r: Reader, d: Any) -> RepairRecord:
    d = obj(r, d, "repairs[]")
    name, count, message = d.get("name"), d.get("count"), d.get("message")
    if not isinstance(name, str) or not isinstance(message, str):
        raise r.fail("a repair record needs a name and a message")
    return RepairRecord(name, integer(0, 2**62)(r, count, "repairs[].count"), message)


SOURCE_PATH = Codec("source_path", _encode_source_path, _decode_source_path)
MESH = Codec("mesh", _encode_mesh, _decode_mesh)
REPORT = Codec("report", _encode_report, _decode_report)
REPAIRS = Codec("repairs", _encode_repairs, _decode_repairs, absent=list)
