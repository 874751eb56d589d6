"""Reading triangle meshes from OBJ, PLY, STL, OFF and glTF/GLB files into arrays.

Every failure raises :class:`geometry.errors.MeshReadError` whose message names the file, says
what is wrong and what to do.  OBJ, OFF and STL are parsed here, strictly and without a Python
loop per record: pymeshlab's OBJ and OFF importers silently drop out-of-range faces, accept
truncated files and skip NaN vertices, and its PLY importer was seen to crash the process in a long
test session.  PLY is parsed here too (ASCII and binary, fast path for equal-size faces);
glTF/GLB goes through :mod:`geometry.io.gltf_io`.

:func:`open_mesh` is what the application calls: read, validate, repair, validate again.
"""

from __future__ import annotations

import logging
import re
import struct
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from geometry.bounded import size_text, stat_regular
from geometry.errors import DualPoseError, MeshReadError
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

_FIX_HINT = "export the mesh again or open a different file"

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


class _Bad(Exception):
    """A problem found while parsing; :func:`load_mesh` adds the file name."""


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
    except _Bad as exc:
        raise MeshReadError(f"{where}: {exc}") from None
    except DualPoseError:
        raise
    except MemoryError:
        raise MeshReadError(
            f"{where}: too large or malformed to read (out of memory); {_FIX_HINT}"
        ) from None
    except Exception as exc:  # a garbage file must never become a traceback
        logger.debug("unexpected failure reading %s", where, exc_info=True)
        raise MeshReadError(
            f"{where}: not a readable {kind.upper()} mesh ({exc.__class__.__name__}: {exc}); "
            f"{_FIX_HINT}"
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
# shared helpers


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
                raise MeshReadError(f"{where}: the file is empty; {_FIX_HINT}")
            for magic, what in _FOREIGN_MAGIC:
                if head.startswith(magic):
                    raise MeshReadError(
                        f"{where}: this is {what}, not a mesh (although its name ends in "
                        f"{suffix}); open a mesh file"
                    )
            kind = _sniff(head, suffix)
            try:
                _check_head(head, kind, st.st_size - bom)
            except _Bad as exc:
                raise MeshReadError(f"{where}: {exc}") from None
            if kind == "gltf":
                return head, kind
            binary = kind == "stl" and _is_binary_stl(head, st.st_size - bom)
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
        raise MeshReadError(f"{where}: the file is empty; {_FIX_HINT}")
    return data, kind


def _is_binary_stl(head: bytes, size: int) -> bool:
    if len(head) < 84:
        return False
    (n,) = struct.unpack_from("<I", head, 80)
    return size == 84 + 50 * n


def _check_head(head: bytes, kind: str, size: int) -> None:
    """Reject from the first bytes what the whole file would only confirm (see _read_bounded)."""
    if kind in ("obj", "off"):
        _check_text(head, kind.upper())
    elif kind == "stl" and not _is_binary_stl(head, size):
        ascii_stl = head.lstrip().startswith(b"solid") and _first_control_byte(
            np.frombuffer(head[:4096], dtype=np.uint8)) < 0
        if ascii_stl:
            _check_text(head, "STL")
        else:
            raise _Bad(_stl_size_problem(
                struct.unpack_from("<I", head, 80)[0] if len(head) >= 84 else -1, size))
    elif kind == "ply":
        _ply_header(head)


def _check_text(data: bytes, fmt: str) -> None:
    """Raise :class:`_Bad` when ``data`` holds a byte that never occurs in a text file."""
    pos = _first_control_byte(np.frombuffer(data, dtype=np.uint8))
    if pos >= 0:
        line = data.count(b"\n", 0, pos) + 1
        raise _Bad(
            f"binary data at byte {pos} (line {line}): this is not a text {fmt} file "
            f"(damaged or not a mesh); {_FIX_HINT}"
        )


def _read_arrays(path: Path, data: bytes, kind: str) -> tuple[FloatArray, IntArray]:
    if kind == "obj":
        return _parse_obj(data)
    if kind == "off":
        return _parse_off(data)
    if kind == "stl":
        return _parse_stl(data)
    if kind == "ply":
        return _read_ply(path, data)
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
        raise _Bad(f"no vertices found: this is not a mesh file; {_FIX_HINT}")
    if faces.shape[0] == 0:
        raise _Bad(
            f"holds {vertices.shape[0]} vertices but no faces (a point cloud?); DualPose needs a "
            "triangle surface: export the mesh with its faces"
        )
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise _Bad(
            f"{_n(int(bad.sum()), 'vertex', 'vertices')} with NaN or infinite coordinates "
            f"(first: vertex "
            f"{first + 1}); fix or re-export the mesh"
        )
    huge = np.abs(vertices).max(axis=1) > MAX_COORDINATE
    if huge.any():
        first = int(np.flatnonzero(huge)[0])
        raise _Bad(
            f"{_n(int(huge.sum()), 'vertex has', 'vertices have')} coordinates beyond "
            f"±{MAX_COORDINATE:g} (first: vertex {first + 1}, "
            f"{np.abs(vertices[first]).max():.3g}): the file is damaged or in absurd units; "
            "rescale the mesh"
        )
    if faces.min() < 0:
        raise _Bad(f"a face refers to a negative vertex index ({int(faces.min())}); the file "
                   "is damaged")
    if faces.max() >= vertices.shape[0]:
        raise _Bad(
            f"a face refers to vertex index {int(faces.max()) + 1 if faces.max() >= 0 else 0} "
            f"but there are only {vertices.shape[0]} vertices; the file is damaged"
        )


def _n(count: int, one: str, many: str) -> str:
    return f"{count} {one if count == 1 else many}"


def _first_control_byte(buf: np.ndarray) -> int:
    """Index of the first byte that never occurs in a text file, or -1."""
    ctrl = ((buf < 32) & (buf != 9) & (buf != 10) & (buf != 11) & (buf != 12) & (buf != 13)) | (
        buf == 127
    )
    hits = np.flatnonzero(ctrl)
    return int(hits[0]) if hits.size else -1


def _normalize_text(data: bytes, fmt: str) -> bytes:
    """Unix line ends, spaces for tabs, comments removed, leading blanks stripped, final newline.

    Raises :class:`_Bad` for binary data.
    """
    _check_text(data, fmt)
    text = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    text = text.translate(_BLANKS)
    text = re.sub(rb"#[^\n]*", b"", text)
    text = re.sub(rb"(?m)^ +", b"", text)
    if not text.endswith(b"\n"):
        text += b"\n"
    return text


_BLANKS = bytes.maketrans(b"\t\x0b\x0c", b"   ")


def _last_line_if_cut(data: bytes) -> str | None:
    """The last line when the file does not end with a line break (a sign of truncation)."""
    if data.endswith((b"\n", b"\r")):
        return None
    tail = data[data.rfind(b"\n") + 1 :].strip()
    if not tail or tail.startswith(b"#"):
        return None
    return tail[:60].decode("utf-8", "replace")


def _line_bounds(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (index of the ``\\n``) of each line of a buffer ending with ``\\n``."""
    ends = np.flatnonzero(buf == 10)
    starts = np.empty_like(ends)
    starts[0] = 0
    starts[1:] = ends[:-1] + 1
    return starts, ends


def _token_counts(buf: np.ndarray, n_lines: int) -> np.ndarray:
    """Number of whitespace-separated tokens on each line of ``buf`` (lines end in ``\\n``)."""
    ws = (buf == 32) | (buf == 10)
    start = ~ws
    start[1:] &= ws[:-1]
    nl = buf == 10
    line_of = np.cumsum(nl) - nl
    return np.bincount(line_of[start], minlength=n_lines)[:n_lines]


def _tokens(buf: np.ndarray, n_lines: int) -> tuple[list[bytes], np.ndarray]:
    """Whitespace tokens of ``buf`` (lines ending in ``\\n``) and the token count of each line."""
    return buf.tobytes().split(), _token_counts(buf, n_lines)


def _numbers(text: bytes, dtype: type, expected: int, what: str, where: Any) -> np.ndarray:
    """All whitespace-separated numbers of ``text`` (``expected`` of them), parsed in C.

    ``np.fromstring`` is several times faster than converting a token list; on any mismatch the
    token list is parsed instead, which names the first bad token.
    """
    if expected == 0:
        return np.zeros(0, dtype=dtype)
    try:
        # numpy < 2.3 only warns (DeprecationWarning) where it stops at a bad token.
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)
            out = np.fromstring(text, dtype=dtype, sep=" ")
        if out.size == expected:
            return out
    except (ValueError, DeprecationWarning):
        pass
    tokens = text.split()
    return _to_float(tokens, what, where) if dtype is np.float64 else _to_int(tokens, what, where)


def _to_float(tokens: list[bytes], what: str, where: Any) -> FloatArray:
    try:
        return np.array(tokens).astype(np.float64)
    except (ValueError, OverflowError):
        for i, t in enumerate(tokens):
            try:
                float(t)
            except ValueError:
                raise _Bad(
                    f"{where(i)}: '{t[:30].decode('utf-8', 'replace')}' is not a "
                    f"number ({what}); the file is damaged or not a mesh"
                ) from None
        raise


def _to_int(tokens: list[bytes], what: str, where: Any) -> IntArray:
    try:
        return np.array(tokens).astype(np.int64)
    except (ValueError, OverflowError):
        for i, t in enumerate(tokens):
            try:
                v = int(t)
                if abs(v) >= 2**62:
                    raise ValueError
            except ValueError:
                raise _Bad(
                    f"{where(i)}: '{t[:30].decode('utf-8', 'replace')}' is not a "
                    f"valid {what}; the file is damaged or not a mesh"
                ) from None
        raise


def _fan(flat: IntArray, first: IntArray, k: IntArray) -> IntArray:
    """Fan triangulation of polygons ``flat[first[p] : first[p] + k[p]]`` (all ``k >= 3``)."""
    if k.size and (k == 3).all():
        return flat.reshape(-1, 3)
    n_tri = k - 2
    poly = np.repeat(np.arange(k.size), n_tri)
    j = np.arange(poly.size) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    s = first[poly]
    return np.stack([flat[s], flat[s + j + 1], flat[s + j + 2]], axis=1)


# --------------------------------------------------------------------------------------------
# OBJ


def _parse_obj(data: bytes) -> tuple[FloatArray, IntArray]:
    """Strict OBJ reader: ``v`` and ``f`` records (``f`` with ``v/vt/vn`` and negative indices)."""
    cut = _last_line_if_cut(data)
    text = _normalize_text(data.replace(b"\\\r\n", b" ").replace(b"\\\n", b" "), "OBJ")
    buf = np.frombuffer(text, dtype=np.uint8)
    starts, ends = _line_bounds(buf)
    n_lines = starts.size
    c0 = buf[starts]
    nxt = buf[np.minimum(starts + 1, buf.size - 1)]
    sep = (starts == ends) | (nxt == 32) | (nxt == 10)
    nonempty = starts < ends
    is_v = nonempty & (c0 == ord("v")) & sep
    is_f = nonempty & (c0 == ord("f")) & sep
    n_v_lines, n_f_lines = int(is_v.sum()), int(is_f.sum())
    if n_v_lines == 0 and n_f_lines == 0:
        raise _Bad(
            "no vertex (v) or face (f) lines: this is not an OBJ mesh (a text file of another "
            "kind?); open a mesh file"
        )
    if cut is not None:
        raise _Bad(
            f"the file ends in the middle of a line ('{cut}', no final line break): it looks "
            "truncated (cut off while saving or copying); export or download it again"
        )
    lengths = ends - starts + 1
    line_no = np.arange(1, n_lines + 1)

    # vertices: blank out the keyword, keep only v lines, parse every token at once
    work = buf.copy()
    work[starts[is_v | is_f]] = 32
    vbuf = work[np.repeat(is_v, lengths)]
    vcount = _token_counts(vbuf, n_v_lines)
    v_line_no = line_no[is_v]
    short = np.flatnonzero(vcount < 3)
    if short.size:
        i = int(short[0])
        raise _Bad(
            f"line {v_line_no[i]}: a vertex needs 3 coordinates, found {vcount[i]}; "
            "the file is damaged or truncated"
        )
    v_first = np.cumsum(vcount) - vcount
    tok_line_v = np.repeat(v_line_no, vcount)
    vals = _numbers(vbuf.tobytes(), np.float64, int(vcount.sum()), "vertex coordinate",
                    lambda i: f"line {tok_line_v[i]}")
    if (vcount == 3).all():
        vertices = vals.reshape(-1, 3)
    else:
        vertices = vals[v_first[:, None] + np.arange(3)]

    # faces: drop the /vt/vn parts, resolve relative indices, fan-triangulate polygons
    fbuf = work[np.repeat(is_f, lengths)].tobytes()
    fbuf = re.sub(rb"/[^ \n]*", b"", fbuf)
    farr = np.frombuffer(fbuf, dtype=np.uint8)
    fcount = _token_counts(farr, n_f_lines)
    f_line_no = line_no[is_f]
    short = np.flatnonzero(fcount < 3)
    if short.size:
        i = int(short[0])
        raise _Bad(
            f"line {f_line_no[i]}: a face needs at least 3 vertices, found {fcount[i]}; "
            "the file is damaged or truncated"
        )
    tok_line_f = np.repeat(f_line_no, fcount)
    raw = _numbers(fbuf, np.int64, int(fcount.sum()), "vertex index",
                   lambda i: f"line {tok_line_f[i]}")
    n_vertices = vertices.shape[0]
    # OBJ spec: a negative index counts back from the last vertex defined *before* the face
    v_before = np.cumsum(is_v)[is_f]
    before = np.repeat(v_before, fcount)
    idx = np.where(raw > 0, raw - 1, before + raw)
    bad = (raw == 0) | (idx < 0) | (idx >= n_vertices)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        r = int(raw[i])
        if r == 0:
            why = "vertex index 0 is not valid (OBJ indices start at 1)"
        elif r < 0:
            why = f"relative index {r} points before the first vertex ({before[i]} defined so far)"
        else:
            why = f"refers to vertex {r} but the file has only {n_vertices} vertices"
        raise _Bad(f"line {tok_line_f[i]}: a face {why}; the file is damaged")
    f_first = np.cumsum(fcount) - fcount
    faces = _fan(idx, f_first, fcount)
    return vertices, faces


# --------------------------------------------------------------------------------------------
# OFF


def _parse_off(data: bytes) -> tuple[FloatArray, IntArray]:
    """OFF / COFF / NOFF text files: header, counts, vertex lines, ``k i1 .. ik`` face lines."""
    cut = _last_line_if_cut(data)
    if re.match(rb"\s*\S*OFF\s+BINARY", data[:64]):
        raise _Bad("binary OFF is not supported; save the mesh as text OFF, OBJ or PLY")
    text = _normalize_text(data, "OFF")
    text = re.sub(rb"\n+", b"\n", text).lstrip(b"\n")
    m = re.match(rb"(?:ST|C|N|4|n)*OFF *\n?", text)
    if m is None:
        raise _Bad("does not start with 'OFF': not an OFF mesh; open a mesh file")
    if b"4" in m.group(0) or b"n" in m.group(0):
        raise _Bad("only 3D OFF files are supported")
    text = text[m.end() :]
    first_nl = text.find(b"\n")
    head = text[:first_nl].split()
    try:
        nv, nf = int(head[0]), int(head[1])
    except (IndexError, ValueError):
        raise _Bad("the vertex/face count line after 'OFF' is missing or damaged") from None
    if nv < 0 or nf < 0:
        raise _Bad("negative vertex or face count in the header")
    body = np.frombuffer(text[first_nl + 1 :], dtype=np.uint8)
    if body.size == 0:
        raise _Bad(f"the header declares {nv} vertices and {nf} faces but no data follows")
    starts, _ = _line_bounds(body)
    n_lines = starts.size
    if n_lines < nv + nf:
        raise _Bad(
            f"the header declares {nv} vertices and {nf} faces ({nv + nf} lines) but only "
            f"{n_lines} data lines follow: the file is truncated; export it again"
        )
    if cut is not None and n_lines == nv + nf:
        raise _Bad(
            f"the file ends in the middle of a line ('{cut}'): it looks truncated; export it again"
        )
    counts = _token_counts(body, n_lines)[: nv + nf]
    first = np.cumsum(counts) - counts
    vcount, fcount = counts[:nv], counts[nv:]
    short = np.flatnonzero(vcount < 3)
    if short.size:
        raise _Bad(f"vertex {int(short[0]) + 1} has fewer than 3 coordinates; the file is damaged")
    tok_line = np.repeat(np.arange(1, nv + nf + 1) + 2, counts)
    nvt = int(vcount.sum())
    split = int(starts[nv]) if nv < n_lines else body.size
    stop = int(starts[nv + nf]) if nv + nf < n_lines else body.size
    vals = _numbers(body[:split].tobytes(), np.float64, nvt, "vertex coordinate",
                    lambda i: f"line {tok_line[i]}")
    vertices = vals[first[:nv, None] + np.arange(3)] if nv else np.zeros((0, 3))
    if nf == 0:
        return vertices, np.zeros((0, 3), dtype=np.int64)
    # face lines may carry colour values (floats) after the indices: read all as floats
    fvals = _numbers(body[split:stop].tobytes(), np.float64, int(fcount.sum()), "face value",
                     lambda i: f"line {tok_line[nvt + i]}")
    ints = np.where(fvals == np.round(fvals), fvals, -1).astype(np.int64)
    ffirst = first[nv:] - nvt
    k = ints[ffirst]
    bad = (k < 3) | (k + 1 > fcount)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        why = "a face needs at least 3" if k[i] < 3 else "its line lists fewer indices"
        raise _Bad(f"face {i + 1} declares {int(k[i])} vertices but {why}; the file is damaged")
    # gather the k indices of each face, skipping the count (and any trailing colour values)
    rel = np.arange(int(k.sum())) - np.repeat(np.cumsum(k) - k, k)
    flat = ints[np.repeat(ffirst + 1, k) + rel]
    faces = _fan(flat, np.cumsum(k) - k, k)
    if faces.size and faces.min() < 0:
        raise _Bad("a face index is negative or not a whole number; the file is damaged")
    if faces.size and faces.max() >= nv:
        raise _Bad(
            f"a face refers to vertex {int(faces.max())} (0-based) but the file has {nv} "
            "vertices; the file is damaged"
        )
    return vertices, faces


# --------------------------------------------------------------------------------------------
# STL

_STL_RECORD = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def _parse_stl(data: bytes) -> tuple[FloatArray, IntArray]:
    """Binary or ASCII STL; equal corner positions are merged (STL stores no connectivity)."""
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:
            tri = np.frombuffer(data, dtype=_STL_RECORD, count=n, offset=84)["v"]
            return _weld_corners(tri.reshape(-1, 3).astype(np.float64))
    else:
        n = -1
    if data.lstrip().startswith(b"solid") and _first_control_byte(
        np.frombuffer(data[:4096], dtype=np.uint8)
    ) < 0:
        return _parse_stl_ascii(data)
    raise _Bad(_stl_size_problem(n, len(data)))


def _stl_size_problem(n: int, size: int) -> str:
    """What is wrong with a binary STL of ``size`` bytes declaring ``n`` triangles (-1: none)."""
    if n >= 0 and size < 84 + 50 * n:
        return (
            f"the binary STL header says {n} triangles ({84 + 50 * n} bytes) but the file has "
            f"{size} bytes: it is truncated or not an STL file; export it again"
        )
    if n >= 0:
        return (
            f"not a valid STL file: its size ({size} bytes) does not match the {n} "
            "triangles its header declares; the file is damaged or not a mesh"
        )
    return f"too short to be an STL file ({size} bytes); {_FIX_HINT}"


def _parse_stl_ascii(data: bytes) -> tuple[FloatArray, IntArray]:
    text = _normalize_text(data, "STL")
    coords = re.findall(rb"(?m)^vertex +(\S+ +\S+ +\S+) *$", text)
    n_facets = len(re.findall(rb"(?m)^endfacet\b", text))
    if not coords:
        raise _Bad("an ASCII STL file with no 'vertex' lines: not a mesh")
    if len(coords) % 3 or len(coords) != 3 * n_facets or not re.search(
        rb"(?m)^endsolid\b", text
    ):
        raise _Bad(
            "the ASCII STL file is incomplete (a facet without 3 vertices or no 'endsolid'): "
            "it is truncated or damaged; export it again"
        )
    vals = _numbers(b" ".join(coords), np.float64, 3 * len(coords), "vertex coordinate",
                    lambda i: f"vertex {i // 3 + 1}")
    return _weld_corners(vals.reshape(-1, 3))


def _weld_corners(corners: FloatArray) -> tuple[FloatArray, IntArray]:
    """Merge equal corner positions, numbering vertices in order of first occurrence."""
    n = corners.shape[0]
    if n == 0:
        return corners, np.zeros((0, 3), dtype=np.int64)
    order = np.lexsort(corners.T[::-1])  # a lexsort is several times faster than unique(axis=0)
    s = corners[order]
    new = np.ones(n, dtype=bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    group = np.cumsum(new) - 1
    first = np.full(int(group[-1]) + 1, n, dtype=np.int64)
    np.minimum.at(first, group, order)
    rank = np.empty(first.size, dtype=np.int64)
    by_first = np.argsort(first, kind="stable")
    rank[by_first] = np.arange(first.size)
    index = np.empty(n, dtype=np.int64)
    index[order] = rank[group]
    return corners[first[by_first]], index.reshape(-1, 3)


# --------------------------------------------------------------------------------------------
# PLY

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


@dataclass
class _PlyElement:
    name: str
    count: int
    # (name, scalar type) or (name, count type, item type) for a list property
    props: list[tuple[str, ...]]

    @property
    def lists(self) -> list[int]:
        return [i for i, p in enumerate(self.props) if len(p) == 3]


def _ply_header(data: bytes) -> tuple[str, list[_PlyElement], int]:
    if not data.startswith(b"ply"):
        raise _Bad("not a PLY file (it does not start with 'ply'); open a mesh file")
    m = re.search(rb"end_header[ \t]*\r?\n", data[:65536])
    if m is None:
        raise _Bad("the PLY header has no 'end_header': the file is truncated or damaged")
    fmt = ""
    elements: list[_PlyElement] = []
    for raw in data[: m.start()].decode("ascii", "replace").splitlines()[1:]:
        w = raw.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        bad = _Bad(f"bad PLY header line '{raw.strip()[:60]}'; the file is damaged")
        if w[0] == "format" and len(w) >= 2:
            fmt = w[1]
        elif w[0] == "element" and len(w) == 3:
            try:
                elements.append(_PlyElement(w[1], int(w[2]), []))
            except ValueError:
                raise bad from None
            if elements[-1].count < 0:
                raise bad
        elif w[0] == "property" and elements:
            if w[1] == "list" and len(w) == 5 and w[2] in _PLY_TYPES and w[3] in _PLY_TYPES:
                elements[-1].props.append((w[4], w[2], w[3]))
            elif len(w) == 3 and w[1] in _PLY_TYPES:
                elements[-1].props.append((w[2], w[1]))
            else:
                raise bad
        else:
            raise bad
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise _Bad(f"unknown PLY format '{fmt}' in the header; the file is damaged")
    return fmt, elements, m.end()


def _read_ply(path: Path, data: bytes) -> tuple[FloatArray, IntArray]:
    """ASCII and binary PLY: ``vertex`` x/y/z and ``face`` vertex_indices lists (polygons ok)."""
    fmt, elements, start = _ply_header(data)
    names = [e.name for e in elements]
    if "vertex" not in names or elements[names.index("vertex")].count == 0:
        raise _Bad("the PLY header declares no vertices: not a mesh")
    vert = elements[names.index("vertex")]
    vprops = [p[0] for p in vert.props]
    if not {"x", "y", "z"} <= set(vprops) or vert.lists:
        raise _Bad("the PLY vertices have no x, y, z properties: not a mesh")
    face = elements[names.index("face")] if "face" in names else None
    if face is None or face.count == 0:
        raise _Bad(
            f"holds {vert.count} vertices but no faces (a point cloud?); DualPose needs a "
            "triangle surface: export the mesh with its faces"
        )
    fl = [i for i in face.lists if face.props[i][0] in ("vertex_indices", "vertex_index")]
    if not fl:
        raise _Bad("the PLY faces have no vertex_indices list; the file is damaged")
    if fmt == "ascii":
        return _read_ply_ascii(data[start:], elements, vert, face, fl[0])
    return _read_ply_binary(data, start, "<" if fmt.endswith("little_endian") else ">",
                            elements, vert, face, fl[0])


def _read_ply_ascii(body: bytes, elements: list[_PlyElement], vert: _PlyElement,
                    face: _PlyElement, li: int) -> tuple[FloatArray, IntArray]:
    text = _normalize_text(body, "PLY")
    text = re.sub(rb"\n+", b"\n", text).lstrip(b"\n")
    buf = np.frombuffer(text, dtype=np.uint8)
    if buf.size == 0:
        raise _Bad("the PLY file has a header but no data: it is truncated")
    starts, _ = _line_bounds(buf)
    need = sum(e.count for e in elements)
    if starts.size < need:
        raise _Bad(
            f"the PLY header declares {vert.count} vertices and {face.count} faces but the "
            "file ends early: it is truncated; export it again"
        )
    toks, counts = _tokens(buf, starts.size)
    first = np.cumsum(counts) - counts
    line0 = 0
    vertices = faces = None
    for e in elements:
        rows = slice(line0, line0 + e.count)
        if e is vert:
            cols = [[p[0] for p in e.props].index(c) for c in ("x", "y", "z")]
            if (counts[rows] < len(e.props)).any():
                raise _Bad("a PLY vertex line has too few values; the file is damaged")
            take = (first[rows, None] + np.asarray(cols)).reshape(-1)
            vals = _to_float([toks[i] for i in take], "vertex coordinate",
                             lambda i: f"vertex {i // 3 + 1}")
            vertices = vals.reshape(-1, 3)
        elif e is face:
            if any(len(p) == 3 for p in e.props[:li]):
                raise _Bad("unsupported PLY face layout (a list before vertex_indices)")
            pos = first[rows] + li
            c = counts[rows]
            kk = _to_int([toks[i] for i in pos], "face size", lambda i: f"face {i + 1}")
            if ((kk < 3) | (kk + li + 1 > c)).any():
                raise _Bad("a PLY face has fewer than 3 vertices or a short line; the file "
                           "is damaged")
            rel = np.arange(int(kk.sum())) - np.repeat(np.cumsum(kk) - kk, kk)
            take = np.repeat(pos + 1, kk) + rel
            flat = _to_int([toks[i] for i in take], "vertex index", lambda i: "a face")
            faces = _fan(flat, np.cumsum(kk) - kk, kk)
        line0 += e.count
    assert vertices is not None and faces is not None
    return vertices, faces


def _read_ply_binary(data: bytes, start: int, endian: str, elements: list[_PlyElement],
                     vert: _PlyElement, face: _PlyElement, li: int
                     ) -> tuple[FloatArray, IntArray]:
    offset = start
    vertices = faces = None
    truncated = _Bad(
        f"the PLY header declares {vert.count} vertices and {face.count} faces but the file "
        "ends early: it is truncated; export it again"
    )
    for e in elements:
        if not e.lists:
            dt = np.dtype([(f"p{i}", endian + _PLY_TYPES[p[1]]) for i, p in enumerate(e.props)])
            if offset + dt.itemsize * e.count > len(data):
                raise truncated
            if e is vert:
                rec = np.frombuffer(data, dtype=dt, count=e.count, offset=offset)
                names = [p[0] for p in e.props]
                vertices = np.stack(
                    [rec[f"p{names.index(c)}"].astype(np.float64) for c in ("x", "y", "z")],
                    axis=1)
            offset += dt.itemsize * e.count
            continue
        if e is not face:
            raise _Bad(f"unsupported PLY element '{e.name}' with a list property")
        faces, offset = _ply_binary_faces(data, offset, endian, e, li, truncated)
    assert vertices is not None and faces is not None
    return vertices, faces


def _ply_binary_faces(data: bytes, offset: int, endian: str, e: _PlyElement, li: int,
                      truncated: _Bad) -> tuple[IntArray, int]:
    """Face records; fast when every face has the same size, one pass per face otherwise."""
    if len(e.lists) != 1:
        raise _Bad("unsupported PLY face layout (several list properties)")
    pre = np.dtype([(f"p{i}", endian + _PLY_TYPES[p[1]]) for i, p in enumerate(e.props[:li])])
    post = np.dtype([(f"q{i}", endian + _PLY_TYPES[p[1]])
                     for i, p in enumerate(e.props[li + 1:])])
    cnt_t = np.dtype(endian + _PLY_TYPES[e.props[li][1]])
    idx_t = np.dtype(endian + _PLY_TYPES[e.props[li][2]])
    if offset + pre.itemsize + cnt_t.itemsize > len(data):
        raise truncated
    k = int(np.frombuffer(data, dtype=cnt_t, count=1, offset=offset + pre.itemsize)[0])
    if k >= 3:
        rec_t = np.dtype([("pre", pre), ("k", cnt_t), ("i", idx_t, (k,)), ("post", post)])
        if offset + rec_t.itemsize * e.count <= len(data):
            rec = np.frombuffer(data, dtype=rec_t, count=e.count, offset=offset)
            if (rec["k"] == k).all():
                flat = rec["i"].astype(np.int64).reshape(-1)
                kk = np.full(e.count, k, dtype=np.int64)
                return _fan(flat, np.arange(e.count) * k, kk), offset + rec_t.itemsize * e.count
    # mixed polygon sizes: walk the records (rare in practice)
    sizes, flat_parts = [], []
    for _ in range(e.count):
        o = offset + pre.itemsize
        if o + cnt_t.itemsize > len(data):
            raise truncated
        kf = int(np.frombuffer(data, dtype=cnt_t, count=1, offset=o)[0])
        o += cnt_t.itemsize
        if kf < 3:
            raise _Bad("a PLY face has fewer than 3 vertices; the file is damaged")
        if o + kf * idx_t.itemsize + post.itemsize > len(data):
            raise truncated
        flat_parts.append(np.frombuffer(data, dtype=idx_t, count=kf, offset=o))
        sizes.append(kf)
        offset = o + kf * idx_t.itemsize + post.itemsize
    kk = np.asarray(sizes, dtype=np.int64)
    flat = np.concatenate(flat_parts).astype(np.int64)
    return _fan(flat, np.cumsum(kk) - kk, kk), offset
