"""Wavefront OBJ: ``v`` and ``f`` records, strictly, without a Python loop per record.

pymeshlab's OBJ importer silently drops out-of-range faces, accepts truncated files and skips
NaN vertices, so the file is parsed here (reached through :func:`geometry.io.meshio.load_mesh`).
"""

from __future__ import annotations

import re

import numpy as np

from geometry.io.mesh_text import (
    MeshParseError,
    fan,
    last_line_if_cut,
    line_bounds,
    normalize_text,
    numbers,
    token_counts,
)
from geometry.types import FloatArray, IntArray


def parse_obj(data: bytes) -> tuple[FloatArray, IntArray]:
    """Strict OBJ reader: ``v`` and ``f`` records (``f`` with ``v/vt/vn`` and negative indices)."""
    cut = last_line_if_cut(data)
    text = normalize_text(data.replace(b"\\\r\n", b" ").replace(b"\\\n", b" "), "OBJ")
    buf = np.frombuffer(text, dtype=np.uint8)
    starts, ends = line_bounds(buf)
    n_lines = starts.size
    c0 = buf[starts]
    nxt = buf[np.minimum(starts + 1, buf.size - 1)]
    sep = (starts == ends) | (nxt == 32) | (nxt == 10)
    nonempty = starts < ends
    is_v = nonempty & (c0 == ord("v")) & sep
    is_f = nonempty & (c0 == ord("f")) & sep
    n_v_lines, n_f_lines = int(is_v.sum()), int(is_f.sum())
    if n_v_lines == 0 and n_f_lines == 0:
        raise MeshParseError(
            "no vertex (v) or face (f) lines: this is not an OBJ mesh (a text file of another "
            "kind?); open a mesh file"
        )
    if cut is not None:
        raise MeshParseError(
            f"the file ends in the middle of a line ('{cut}', no final line break): it looks "
            "truncated (cut off while saving or copying); export or download it again"
        )
    lengths = ends - starts + 1
    line_no = np.arange(1, n_lines + 1)

    # vertices: blank out the keyword, keep only v lines, parse every token at once
    work = buf.copy()
    work[starts[is_v | is_f]] = 32
    vbuf = work[np.repeat(is_v, lengths)]
    vcount = token_counts(vbuf, n_v_lines)
    v_line_no = line_no[is_v]
    _too_short(vcount, v_line_no, "a vertex needs 3 coordinates")
    v_first = np.cumsum(vcount) - vcount
    tok_line_v = np.repeat(v_line_no, vcount)
    vals = numbers(vbuf.tobytes(), np.float64, int(vcount.sum()), "vertex coordinate",
                   lambda i: f"line {tok_line_v[i]}")
    if (vcount == 3).all():
        vertices = vals.reshape(-1, 3)
    else:
        vertices = vals[v_first[:, None] + np.arange(3)]

    # faces: drop the /vt/vn parts, resolve relative indices, fan-triangulate polygons
    fbuf = work[np.repeat(is_f, lengths)].tobytes()
    fbuf = re.sub(rb"/[^ \n]*", b"", fbuf)
    farr = np.frombuffer(fbuf, dtype=np.uint8)
    fcount = token_counts(farr, n_f_lines)
    f_line_no = line_no[is_f]
    _too_short(fcount, f_line_no, "a face needs at least 3 vertices")
    tok_line_f = np.repeat(f_line_no, fcount)
    raw = numbers(fbuf, np.int64, int(fcount.sum()), "vertex index",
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
        raise MeshParseError(f"line {tok_line_f[i]}: a face {why}; the file is damaged")
    f_first = np.cumsum(fcount) - fcount
    faces = fan(idx, f_first, fcount)
    return vertices, faces


def _too_short(counts: IntArray, line_no: IntArray, need: str) -> None:
    """Raise for the first record with fewer than 3 values (``counts``, at lines ``line_no``);
    ``need`` says what a record needs."""
    short = np.flatnonzero(counts < 3)
    if short.size:
        i = int(short[0])
        raise MeshParseError(
            f"line {line_no[i]}: {need}, found {counts[i]}; the file is damaged or truncated"
        )
