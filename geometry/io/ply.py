"""PLY meshes, ASCII and binary: ``vertex`` x/y/z and ``face`` vertex_indices lists.

Parsed here (with a fast path for binary files whose faces all have the same size): pymeshlab's
PLY importer was seen to crash the process in a long test session.  Reached through
:func:`geometry.io.meshio.load_mesh`, whose bounded read checks the header first
(:func:`ply_header`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from geometry.io.mesh_text import (
    MeshParseError,
    fan,
    line_bounds,
    normalize_text,
    to_float,
    to_int,
    tokens,
)
from geometry.types import FloatArray, IntArray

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


def ply_header(data: bytes) -> tuple[str, list[_PlyElement], int]:
    """The format, the declared elements and the offset of the data of a PLY file."""
    if not data.startswith(b"ply"):
        raise MeshParseError("not a PLY file (it does not start with 'ply'); open a mesh file")
    m = re.search(rb"end_header[ \t]*\r?\n", data[:65536])
    if m is None:
        raise MeshParseError("the PLY header has no 'end_header': the file is truncated or damaged")
    fmt = ""
    elements: list[_PlyElement] = []
    for raw in data[: m.start()].decode("ascii", "replace").splitlines()[1:]:
        w = raw.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        if w[0] == "format" and len(w) >= 2:
            fmt = w[1]
        elif not _declare(w, elements):
            raise MeshParseError(f"bad PLY header line '{raw.strip()[:60]}'; the file is damaged")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise MeshParseError(f"unknown PLY format '{fmt}' in the header; the file is damaged")
    return fmt, elements, m.end()


def _declare(w: list[str], elements: list[_PlyElement]) -> bool:
    """Add the element or property that header line ``w`` (its words) declares to ``elements``;
    False when the line is no well-formed declaration."""
    if w[0] == "element" and len(w) == 3:
        try:
            elements.append(_PlyElement(w[1], int(w[2]), []))
        except ValueError:
            return False
        return elements[-1].count >= 0
    if w[0] != "property" or not elements:
        return False
    if len(w) == 5 and w[1] == "list" and w[2] in _PLY_TYPES and w[3] in _PLY_TYPES:
        elements[-1].props.append((w[4], w[2], w[3]))
    elif len(w) == 3 and w[1] in _PLY_TYPES:
        elements[-1].props.append((w[2], w[1]))
    else:
        return False
    return True


def read_ply(data: bytes) -> tuple[FloatArray, IntArray]:
    """ASCII and binary PLY: ``vertex`` x/y/z and ``face`` vertex_indices lists (polygons ok)."""
    fmt, elements, start = ply_header(data)
    names = [e.name for e in elements]
    if "vertex" not in names or elements[names.index("vertex")].count == 0:
        raise MeshParseError("the PLY header declares no vertices: not a mesh")
    vert = elements[names.index("vertex")]
    vprops = [p[0] for p in vert.props]
    if not {"x", "y", "z"} <= set(vprops) or vert.lists:
        raise MeshParseError("the PLY vertices have no x, y, z properties: not a mesh")
    face = elements[names.index("face")] if "face" in names else None
    if face is None or face.count == 0:
        raise MeshParseError(
            f"holds {vert.count} vertices but no faces (a point cloud?); DualPose needs a "
            "triangle surface: export the mesh with its faces"
        )
    fl = [i for i in face.lists if face.props[i][0] in ("vertex_indices", "vertex_index")]
    if not fl:
        raise MeshParseError("the PLY faces have no vertex_indices list; the file is damaged")
    if fmt == "ascii":
        return _read_ply_ascii(data[start:], elements, vert, face, fl[0])
    return _read_ply_binary(data, start, "<" if fmt.endswith("little_endian") else ">",
                            elements, vert, face, fl[0])


def _read_ply_ascii(body: bytes, elements: list[_PlyElement], vert: _PlyElement,
                    face: _PlyElement, li: int) -> tuple[FloatArray, IntArray]:
    text = normalize_text(body, "PLY")
    text = re.sub(rb"\n+", b"\n", text).lstrip(b"\n")
    buf = np.frombuffer(text, dtype=np.uint8)
    if buf.size == 0:
        raise MeshParseError("the PLY file has a header but no data: it is truncated")
    starts, _ = line_bounds(buf)
    need = sum(e.count for e in elements)
    if starts.size < need:
        raise MeshParseError(
            f"the PLY header declares {vert.count} vertices and {face.count} faces but the "
            "file ends early: it is truncated; export it again"
        )
    toks, counts = tokens(buf, starts.size)
    first = np.cumsum(counts) - counts
    line0 = 0
    vertices = faces = None
    for e in elements:
        rows = slice(line0, line0 + e.count)
        if e is vert:
            cols = [[p[0] for p in e.props].index(c) for c in ("x", "y", "z")]
            if (counts[rows] < len(e.props)).any():
                raise MeshParseError("a PLY vertex line has too few values; the file is damaged")
            take = (first[rows, None] + np.asarray(cols)).reshape(-1)
            vals = to_float([toks[i] for i in take], "vertex coordinate",
                            lambda i: f"vertex {i // 3 + 1}")
            vertices = vals.reshape(-1, 3)
        elif e is face:
            if any(len(p) == 3 for p in e.props[:li]):
                raise MeshParseError("unsupported PLY face layout (a list before vertex_indices)")
            pos = first[rows] + li
            c = counts[rows]
            kk = to_int([toks[i] for i in pos], "face size", lambda i: f"face {i + 1}")
            if ((kk < 3) | (kk + li + 1 > c)).any():
                raise MeshParseError("a PLY face has fewer than 3 vertices or a short line; "
                                     "the file is damaged")
            rel = np.arange(int(kk.sum())) - np.repeat(np.cumsum(kk) - kk, kk)
            take = np.repeat(pos + 1, kk) + rel
            flat = to_int([toks[i] for i in take], "vertex index", lambda i: "a face")
            faces = fan(flat, np.cumsum(kk) - kk, kk)
        line0 += e.count
    assert vertices is not None and faces is not None
    return vertices, faces


def _read_ply_binary(data: bytes, start: int, endian: str, elements: list[_PlyElement],
                     vert: _PlyElement, face: _PlyElement, li: int
                     ) -> tuple[FloatArray, IntArray]:
    offset = start
    vertices = faces = None
    truncated = MeshParseError(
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
            raise MeshParseError(f"unsupported PLY element '{e.name}' with a list property")
        faces, offset = _ply_binary_faces(data, offset, endian, e, li, truncated)
    assert vertices is not None and faces is not None
    return vertices, faces


def _ply_binary_faces(data: bytes, offset: int, endian: str, e: _PlyElement, li: int,
                      truncated: MeshParseError) -> tuple[IntArray, int]:
    """Face records; fast when every face has the same size, one pass per face otherwise."""
    if len(e.lists) != 1:
        raise MeshParseError("unsupported PLY face layout (several list properties)")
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
                return fan(flat, np.arange(e.count) * k, kk), offset + rec_t.itemsize * e.count
    # mixed polygon sizes: walk the records (rare in practice)
    sizes, flat_parts = [], []
    for _ in range(e.count):
        o = offset + pre.itemsize
        if o + cnt_t.itemsize > len(data):
            raise truncated
        kf = int(np.frombuffer(data, dtype=cnt_t, count=1, offset=o)[0])
        o += cnt_t.itemsize
        if kf < 3:
            raise MeshParseError("a PLY face has fewer than 3 vertices; the file is damaged")
        if o + kf * idx_t.itemsize + post.itemsize > len(data):
            raise truncated
        flat_parts.append(np.frombuffer(data, dtype=idx_t, count=kf, offset=o))
        sizes.append(kf)
        offset = o + kf * idx_t.itemsize + post.itemsize
    kk = np.asarray(sizes, dtype=np.int64)
    flat = np.concatenate(flat_parts).astype(np.int64)
    return fan(flat, np.cumsum(kk) - kk, kk), offset
