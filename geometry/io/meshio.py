"""Reading triangle meshes from OBJ, PLY, STL, OFF and glTF/GLB files into arrays.

Every failure raises :class:`geometry.errors.MeshReadError` whose message names the file, says
what is wrong and what to do.  OBJ, OFF and STL are parsed by this package, strictly and without
a Python loop per record (:mod:`geometry.io.obj`, :mod:`geometry.io.off`, :mod:`geometry.io.stl`):
pymeshlab's OBJ and OFF importers silently drop out-of-range faces, accept truncated files and
skip NaN vertices, and its PLY importer was seen to crash the process in a long test session.
PLY is parsed here too (:mod:`geometry.io.ply`, ASCII and binary, fast path for equal-size
faces); glTF/GLB goes through :mod:`geometry.io.gltf_io`.  This module is the front end they
all go through: the bounded read (:func:`_read_bounded`), the format sniffing and the checks of
the arrays read (:func:`_check_arrays`).

:func:`open_mesh` is what the application calls: read, validate, repair, validate again.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from geometry.bounded import size_text, stat_regular
from geometry.errors import DualPoseError, MeshReadError
from geometry.io.mesh_text import FIX_HINT, MeshParseError, check_text
from geometry.io.obj import parse_obj
from geometry.io.off import parse_off
from geometry.io.ply import ply_header, read_ply
from geometry.io.stl import check_stl_head, is_binary_stl, parse_stl
from geometry.mesh import TriMesh
from geometry.types import FloatArray, IntArray

if TYPE_CHECKING:  # imported where used: load_mesh alone needs no scipy
    from geometry.repair import RepairRecord
    from geometry.validate import ValidationReport

logger = logging.getLogger(__name__)

#: File endings :func:`load_mesh` reads.
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")


#: Leading bytes of common files that are not meshes, for a helpful message.
_FOREIGN_MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a ZIP archive"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"BM", "a BMP image"),
    (b"\x7fELF", "a program (ELF executable)"),
    (b"Kaydara FBX Binary", "an FBX file"),
)


#: Bytes read first, to sniff the format and reject a foreign or binary file without reading it.
HEAD_BYTES = 1 << 16


#: Largest text mesh file read (OBJ, OFF, ASCII PLY/STL): parsing takes about 16 times the file
#: size in memory (measured on lucy_100k.obj, 3.7 MB per 100k faces), so this is about 4 GB
#: for some 7M faces.
MAX_TEXT_BYTES = 256 * 1024**2


#: Largest binary mesh file read (binary PLY/STL: some 20M faces).
MAX_BINARY_BYTES = 1024**3


#: Largest vertex coordinate accepted: squared distances and volumes of larger ones overflow
#: (1e300 squared is inf); 1e12 is a billion kilometres in millimetres.
MAX_COORDINATE = 1e12


# --------------------------------------------------------------------------------------------
# public API


def load_mesh(path: str | Path) -> TriMesh:
    """Read a triangle mesh.

    Polygons are triangulated as fans; the vertices are kept in file order and not welded.

    Parameters
    ----------
    path : str or Path
        An ``.obj``, ``.ply``, ``.stl``, ``.off``, ``.gltf`` or ``.glb`` file.  glTF files give
        all their triangle primitives merged, in world coordinates.

    Returns
    -------
    TriMesh
        Vertices ``(n, 3) float64`` and faces ``(m, 3) int64`` as stored in the file
        (no welding, no repair: see :mod:`geometry.repair`).  STL stores no shared vertices, so
        its exactly equal corner positions are merged (first occurrence order).

    Raises
    ------
    MeshReadError
        If the file is missing, empty, truncated, binary garbage, not a mesh, of an unknown type,
        has indices out of range or non-finite coordinates, or holds no faces.  The message names
        the file and the problem.

    References
    ----------
    Input stage of Chen et al. 2009 (section III: the method starts from a closed triangle mesh).
    """
    path = Path(path)
    where = str(path)
    suffix = path.suffix.lower()
    if path.is_dir():
        raise MeshReadError(f"{where}: is a folder, not a mesh file")
    if suffix not in MESH_SUFFIXES:
        raise MeshReadError(
            f"{where}: unknown mesh type '{suffix or '(no extension)'}'; "
            f"DualPose reads {', '.join(MESH_SUFFIXES)} files"
        )
    data, kind = _read_bounded(path, suffix)
    try:
        # damaged numbers may overflow or turn NaN in casts: _check_arrays reports them
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            vertices, faces = _read_arrays(path, data, kind)
            _check_arrays(vertices, faces)
    except MeshParseError as exc:
        raise MeshReadError(f"{where}: {exc}") from None
    except DualPoseError:
        raise
    except MemoryError:
        raise MeshReadError(
            f"{where}: too large or malformed to read (out of memory); {FIX_HINT}"
        ) from None
    except Exception as exc:  # a garbage file must never become a traceback
        logger.debug("unexpected failure reading %s", where, exc_info=True)
        raise MeshReadError(
            f"{where}: not a readable {kind.upper()} mesh ({exc.__class__.__name__}: {exc}); "
            f"{FIX_HINT}"
        ) from None
    if kind != suffix[1:] and not (kind == "gltf" and suffix == ".glb"):
        logger.warning("%s: content is %s although named %s", where, kind.upper(), suffix)
    return TriMesh(vertices, faces, path.stem)


@dataclass(frozen=True, eq=False)
class OpenedMesh:
    """A mesh file as the application opens it.

    Attributes
    ----------
    mesh : TriMesh
        The repaired mesh (or the mesh as read when ``repair=False``).
    report : ValidationReport
        Validation of the mesh as read from the file.
    repairs : tuple of RepairRecord
        What the repair changed (empty when nothing was done).
    vertex_map : (n_read,) int64
        New index of each vertex of the file, ``-1`` where it was dropped.
    final_report : ValidationReport
        Validation of ``mesh``.
    path : Path
        The file.
    """

    mesh: TriMesh
    report: ValidationReport
    repairs: tuple[RepairRecord, ...]
    vertex_map: IntArray
    final_report: ValidationReport
    path: Path


def open_mesh(path: str | Path, *, repair: bool = True, **repair_options: Any) -> OpenedMesh:
    """Read, validate and (optionally) repair a mesh file.

    Parameters
    ----------
    path : str or Path
        A mesh file (see :func:`load_mesh`).
    repair : bool
        Run :func:`geometry.repair.repair_mesh` on the mesh as read.
    **repair_options
        Keyword options of :func:`geometry.repair.repair_mesh`.

    Returns
    -------
    OpenedMesh

    Raises
    ------
    MeshReadError
        As :func:`load_mesh`.

    References
    ----------
    Input stage of Chen et al. 2009 (section III).
    """
    from geometry.repair import repair_mesh
    from geometry.validate import validate_mesh

    path = Path(path)
    mesh = load_mesh(path)
    report = validate_mesh(mesh)
    if repair:
        result = repair_mesh(mesh, **repair_options)
        final = validate_mesh(result.mesh) if result.records else report
        vmap = result.vertex_map
        return OpenedMesh(result.mesh, report, result.records, vmap, final, path)
    vmap = np.arange(mesh.n_vertices, dtype=np.int64)
    vmap.flags.writeable = False
    return OpenedMesh(mesh, report, (), vmap, report, path)


# --------------------------------------------------------------------------------------------
# the bounded read and the checks every format goes through


def _read_bounded(path: Path, suffix: str) -> tuple[bytes, str]:
    """The bytes of a mesh file and its format, in memory bounded by the file's kind.

    The first :data:`HEAD_BYTES` are read first: an empty file, a foreign file, binary data in a
    text format and a binary STL whose size does not match its header are rejected from them,
    without reading the rest; a file larger than its format's limit is rejected from its size.
    A glTF file is not read here (:mod:`geometry.io.gltf_io` reads it); its data is the head.
    """
    where = str(path)
    st = stat_regular(path, what="mesh file", error=MeshReadError, name=where)
    try:
        with path.open("rb") as fh:
            head = fh.read(HEAD_BYTES)
            bom = 3 if head.startswith(b"\xef\xbb\xbf") else 0  # it would hide the first record
            head = head[bom:]
            if not head.strip() and st.st_size <= HEAD_BYTES:
                raise MeshReadError(f"{where}: the file is empty; {FIX_HINT}")
            for magic, what in _FOREIGN_MAGIC:
                if head.startswith(magic):
                    raise MeshReadError(
                        f"{where}: this is {what}, not a mesh (although its name ends in "
                        f"{suffix}); open a mesh file"
                    )
            kind = _sniff(head, suffix)
            try:
                _check_head(head, kind, st.st_size - bom)
            except MeshParseError as exc:
                raise MeshReadError(f"{where}: {exc}") from None
            if kind == "gltf":
                return head, kind
            binary = kind == "stl" and is_binary_stl(head, st.st_size - bom)
            binary |= kind == "ply" and b"format ascii" not in head[:4096]
            limit = MAX_BINARY_BYTES if binary else MAX_TEXT_BYTES
            if st.st_size > limit:
                raise MeshReadError(
                    f"{where}: the file is {size_text(st.st_size)}, larger than DualPose reads "
                    f"({'binary' if binary else 'text'} {kind.upper()} up to "
                    f"{size_text(limit)}); simplify the mesh"
                    + ("" if binary else " or save it as binary PLY")
                )
            data = head + fh.read()
    except MeshReadError:
        raise
    except (OSError, MemoryError) as exc:
        raise MeshReadError(f"{where}: cannot be read ({exc.__class__.__name__}: "
                            f"{getattr(exc, 'strerror', None) or exc or 'out of memory'})"
                            ) from None
    if not data.strip():
        raise MeshReadError(f"{where}: the file is empty; {FIX_HINT}")
    return data, kind


def _check_head(head: bytes, kind: str, size: int) -> None:
    """Reject from the first bytes what the whole file would only confirm (see _read_bounded)."""
    if kind in ("obj", "off"):
        check_text(head, kind.upper())
    elif kind == "stl":
        check_stl_head(head, size)
    elif kind == "ply":
        ply_header(head)


def _read_arrays(path: Path, data: bytes, kind: str) -> tuple[FloatArray, IntArray]:
    if kind == "obj":
        return parse_obj(data)
    if kind == "off":
        return parse_off(data)
    if kind == "stl":
        return parse_stl(data)
    if kind == "ply":
        return read_ply(data)
    from geometry.io.gltf_io import read_gltf_mesh

    gm = read_gltf_mesh(path)
    return gm.vertices, gm.faces


def _sniff(data: bytes, suffix: str) -> str:
    """The format of ``data``: by content where it is unambiguous, else by ``suffix``."""
    head = data[:64].lstrip()
    if head.startswith(b"ply") and head[3:4] in (b"\n", b"\r", b" "):
        return "ply"
    if data.startswith(b"glTF"):
        return "gltf"
    if re.match(rb"(?:ST|C|N|4|n)*OFF\b", head) and suffix != ".obj":
        return "off"
    return {".gltf": "gltf", ".glb": "gltf"}.get(suffix, suffix[1:])


def _check_arrays(vertices: FloatArray, faces: IntArray) -> None:
    if vertices.shape[0] == 0:
        raise MeshParseError(f"no vertices found: this is not a mesh file; {FIX_HINT}")
    if faces.shape[0] == 0:
        raise MeshParseError(
            f"holds {vertices.shape[0]} vertices but no faces (a point cloud?); DualPose needs a "
            "triangle surface: export the mesh with its faces"
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise MeshParseError(
            f"{_n(int(bad.sum()), 'vertex', 'vertices')} with NaN or infinite coordinates "
            f"(first: vertex "
            f"{first + 1}); fix or re-export the mesh"
        )
    huge = np.abs(vertices).max(axis=1) > MAX_COORDINATE
    if huge.any():
        first = int(np.flatnonzero(huge)[0])
        raise MeshParseError(
            f"{_n(int(huge.sum()), 'vertex has', 'vertices have')} coordinates beyond "
            f"±{MAX_COORDINATE:g} (first: vertex {first + 1}, "
            f"{np.abs(vertices[first]).max():.3g}): the file is damaged or in absurd units; "
            "rescale the mesh"
        )
    if faces.min() < 0:
        raise MeshParseError(f"a face refers to a negative vertex index ({int(faces.min())}); "
                             "the file is damaged")
    if faces.max() >= vertices.shape[0]:
        raise MeshParseError(
            f"a face refers to vertex index {int(faces.max()) + 1 if faces.max() >= 0 else 0} "
            f"but there are only {vertices.shape[0]} vertices; the file is damaged"
        )


def _n(count: int, one: str, many: str) -> str:
    return f"{count} {one if count == 1 else many}"
