"""STL meshes, binary and ASCII; equal corner positions are merged (STL stores no connectivity).

Reached through :func:`geometry.io.meshio.load_mesh`, whose bounded read rejects a binary STL
whose size does not match its header (:func:`check_stl_head`) before reading the rest.
"""

from __future__ import annotations

import re
import struct

import numpy as np

from geometry.io.mesh_text import (
    FIX_HINT,
    MeshParseError,
    check_text,
    first_control_byte,
    normalize_text,
    numbers,
)
from geometry.types import FloatArray, IntArray

_STL_RECORD = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def is_binary_stl(head: bytes, size: int) -> bool:
    """Whether a file of ``size`` bytes starting with ``head`` is a binary STL (its size matches
    the triangle count in its header)."""
    n = _declared(head)
    return n >= 0 and size == 84 + 50 * n


def _declared(data: bytes) -> int:
    """The triangle count of a binary STL header, -1 when ``data`` is too short to hold one."""
    return struct.unpack_from("<I", data, 80)[0] if len(data) >= 84 else -1


def _is_ascii(data: bytes) -> bool:
    """Whether STL data starts as an ASCII file: ``solid``, no binary byte in the first 4 kB."""
    return data.lstrip().startswith(b"solid") and first_control_byte(
        np.frombuffer(data[:4096], dtype=np.uint8)
    ) < 0


def check_stl_head(head: bytes, size: int) -> None:
    """Reject from the first bytes of a ``size``-byte file what the whole file would only confirm.

    A binary STL whose size does not match its header, or binary data in an ASCII STL, raises
    :class:`MeshParseError` before the rest of the file is read.
    """
    if is_binary_stl(head, size):
        return
    if not _is_ascii(head):
        raise MeshParseError(stl_size_problem(_declared(head), size))
    check_text(head, "STL")


def parse_stl(data: bytes) -> tuple[FloatArray, IntArray]:
    """Binary or ASCII STL; equal corner positions are merged (STL stores no connectivity)."""
    n = _declared(data)
    if is_binary_stl(data, len(data)):
        tri = np.frombuffer(data, dtype=_STL_RECORD, count=n, offset=84)["v"]
        return _weld_corners(tri.reshape(-1, 3).astype(np.float64))
    if _is_ascii(data):
        return _parse_stl_ascii(data)
    raise MeshParseError(stl_size_problem(n, len(data)))


def stl_size_problem(n: int, size: int) -> str:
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
    return f"too short to be an STL file ({size} bytes); {FIX_HINT}"


def _parse_stl_ascii(data: bytes) -> tuple[FloatArray, IntArray]:
    text = normalize_text(data, "STL")
    coords = re.findall(rb"(?m)^vertex +(\S+ +\S+ +\S+) *$", text)
    n_facets = len(re.findall(rb"(?m)^endfacet\b", text))
    if not coords:
        raise MeshParseError("an ASCII STL file with no 'vertex' lines: not a mesh")
    if len(coords) % 3 or len(coords) != 3 * n_facets or not re.search(
        rb"(?m)^endsolid\b", text
    ):
        raise MeshParseError(
            "the ASCII STL file is incomplete (a facet without 3 vertices or no 'endsolid'): "
            "it is truncated or damaged; export it again"
        )
    vals = numbers(b" ".join(coords), np.float64, 3 * len(coords), "vertex coordinate",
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
