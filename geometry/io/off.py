"""OFF / COFF / NOFF text meshes: header, counts, vertex lines, ``k i1 .. ik`` face lines.

Parsed here rather than by pymeshlab, whose OFF importer silently drops out-of-range faces and
accepts truncated files (reached through :func:`geometry.io.meshio.load_mesh`).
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


def parse_off(data: bytes) -> tuple[FloatArray, IntArray]:
    """OFF / COFF / NOFF text files: header, counts, vertex lines, ``k i1 .. ik`` face lines."""
    cut = last_line_if_cut(data)
    nv, nf, body = _off_header(data)
    starts, _ = line_bounds(body)
    n_lines = starts.size
    if n_lines < nv + nf:
        raise MeshParseError(
            f"the header declares {nv} vertices and {nf} faces ({nv + nf} lines) but only "
            f"{n_lines} data lines follow: the file is truncated; export it again"
        )
    if cut is not None and n_lines == nv + nf:
        raise MeshParseError(
            f"the file ends in the middle of a line ('{cut}'): it looks truncated; export it again"
        )
    counts = token_counts(body, n_lines)[: nv + nf]
    first = np.cumsum(counts) - counts
    vcount, fcount = counts[:nv], counts[nv:]
    short = np.flatnonzero(vcount < 3)
    if short.size:
        raise MeshParseError(
            f"vertex {int(short[0]) + 1} has fewer than 3 coordinates; the file is damaged")
    tok_line = np.repeat(np.arange(1, nv + nf + 1) + 2, counts)
    nvt = int(vcount.sum())
    split = int(starts[nv]) if nv < n_lines else body.size
    stop = int(starts[nv + nf]) if nv + nf < n_lines else body.size
    vals = numbers(body[:split].tobytes(), np.float64, nvt, "vertex coordinate",
                   lambda i: f"line {tok_line[i]}")
    vertices = vals[first[:nv, None] + np.arange(3)] if nv else np.zeros((0, 3))
    if nf == 0:
        return vertices, np.zeros((0, 3), dtype=np.int64)
    # face lines may carry colour values (floats) after the indices: read all as floats
    fvals = numbers(body[split:stop].tobytes(), np.float64, int(fcount.sum()), "face value",
                    lambda i: f"line {tok_line[nvt + i]}")
    return vertices, _off_faces(fvals, first[nv:] - nvt, fcount, nv)


def _off_header(data: bytes) -> tuple[int, int, np.ndarray]:
    """The vertex and face counts of an OFF file and its data lines (normalized, as bytes)."""
    if re.match(rb"\s*\S*OFF\s+BINARY", data[:64]):
        raise MeshParseError("binary OFF is not supported; save the mesh as text OFF, OBJ or PLY")
    text = normalize_text(data, "OFF")
    text = re.sub(rb"\n+", b"\n", text).lstrip(b"\n")
    m = re.match(rb"(?:ST|C|N|4|n)*OFF *\n?", text)
    if m is None:
        raise MeshParseError("does not start with 'OFF': not an OFF mesh; open a mesh file")
    if b"4" in m.group(0) or b"n" in m.group(0):
        raise MeshParseError("only 3D OFF files are supported")
    text = text[m.end() :]
    first_nl = text.find(b"\n")
    head = text[:first_nl].split()
    try:
        nv, nf = int(head[0]), int(head[1])
    except (IndexError, ValueError):
        raise MeshParseError(
            "the vertex/face count line after 'OFF' is missing or damaged") from None
    if nv < 0 or nf < 0:
        raise MeshParseError("negative vertex or face count in the header")
    body = np.frombuffer(text[first_nl + 1 :], dtype=np.uint8)
    if body.size == 0:
        raise MeshParseError(
            f"the header declares {nv} vertices and {nf} faces but no data follows")
    return nv, nf, body


def _off_faces(fvals: FloatArray, ffirst: IntArray, fcount: IntArray, nv: int) -> IntArray:
    """Triangles of the face lines' values ``fvals`` (line ``i`` starts at ``ffirst[i]`` and has
    ``fcount[i]`` values: ``k``, ``k`` indices, maybe colour values) for ``nv`` vertices."""
    ints = np.where(fvals == np.round(fvals), fvals, -1).astype(np.int64)
    k = ints[ffirst]
    bad = (k < 3) | (k + 1 > fcount)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        why = "a face needs at least 3" if k[i] < 3 else "its line lists fewer indices"
        raise MeshParseError(
            f"face {i + 1} declares {int(k[i])} vertices but {why}; the file is damaged")
    # gather the k indices of each face, skipping the count (and any trailing colour values)
    rel = np.arange(int(k.sum())) - np.repeat(np.cumsum(k) - k, k)
    flat = ints[np.repeat(ffirst + 1, k) + rel]
    faces = fan(flat, np.cumsum(k) - k, k)
    if faces.size and faces.min() < 0:
        raise MeshParseError("a face index is negative or not a whole number; the file is damaged")
    if faces.size and faces.max() >= nv:
        raise MeshParseError(
            f"a face refers to vertex {int(faces.max())} (0-based) but the file has {nv} "
            "vertices; the file is damaged"
        )
    return faces
