"""Reading and writing rigs in the RigNet ``rig_info`` text format.

One record per line: ``joints NAME X Y Z``, ``root NAME``, ``hier PARENT CHILD``,
``skin VERTEX JOINT W [JOINT W ...]`` (0-based vertex index).  Joint rest frames get identity
rotation (the format stores positions only).

References
----------
Xu, Zhou, Kalogerakis, Landreth, Singh (2020), "RigNet: Neural Rigging for Articulated Characters".
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from geometry.atomic import write_atomic
from geometry.bounded import MAX_TEXT_BYTES, read_bounded
from geometry.errors import DualPoseError
from geometry.rig import MAX_COORDINATE, Rig, frames_from_positions
from geometry.types import IntArray

logger = logging.getLogger(__name__)


class RigReadError(DualPoseError):
    """A rig file could not be read."""


#: most rows a skin read without a mesh may have (a larger vertex index is damage)
_MAX_VERTICES = 2**31


@dataclass(frozen=True)
class _Records:
    """The file's records, in file order."""

    joints: list[tuple[str, tuple[float, float, float]]]  # name, position
    roots: list[tuple[int, str]]  # line, joint name
    hier: list[tuple[int, str, str]]  # line, parent, child
    skin: list[tuple[int, int, list[str], list[float]]]  # line, vertex, joints, weights


def _joint_line(_lineno: int, parts: list[str]) -> tuple[str, tuple[float, float, float]]:
    if len(parts) != 5:
        raise ValueError("'joints' needs a name and three coordinates")
    xyz = (_number(parts[2]), _number(parts[3]), _number(parts[4]))
    if not all(abs(c) <= MAX_COORDINATE for c in xyz):  # NaN fails too
        what = "not finite" if not all(map(math.isfinite, xyz)) else "too large"
        raise ValueError(f"the coordinates of joint {parts[1]!r} are {what} "
                         f"(at most {MAX_COORDINATE:g})")
    return parts[1], xyz


def _root_line(lineno: int, parts: list[str]) -> tuple[int, str]:
    if len(parts) != 2:
        raise ValueError("'root' needs one joint name")
    return lineno, parts[1]


def _hier_line(lineno: int, parts: list[str]) -> tuple[int, str, str]:
    if len(parts) != 3:
        raise ValueError("'hier' needs a parent and a child joint name")
    return lineno, parts[1], parts[2]


def _skin_line(lineno: int, parts: list[str]) -> tuple[int, int, list[str], list[float]]:
    if len(parts) < 4 or (len(parts) - 2) % 2:
        raise ValueError("a skin line needs a vertex and joint/weight pairs")
    try:
        vertex = int(parts[1])
    except ValueError:
        raise ValueError(f"vertex index {parts[1]!r} is not a whole number") from None
    ws = [_number(w) for w in parts[3::2]]
    if not all(math.isfinite(w) for w in ws):
        raise ValueError("a skin weight is not finite")
    if any(w < 0 for w in ws):
        raise ValueError("a skin weight is negative")
    return lineno, vertex, parts[2::2], ws


def _read_records(path: Path) -> _Records:
    """Every record of the file, each line checked by the parser of its tag."""
    try:
        text = read_bounded(path, limit=MAX_TEXT_BYTES, what="rig file",
                            error=RigReadError).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RigReadError(f"{path.name}: cannot read the rig file ({exc})") from None
    records = _Records([], [], [], [])
    parsers: dict[str, tuple[Callable[[int, list[str]], Any], list[Any]]] = {
        "joints": (_joint_line, records.joints),
        "root": (_root_line, records.roots),
        "hier": (_hier_line, records.hier),
        "skin": (_skin_line, records.skin),
    }
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            if parts[0] not in parsers:
                raise ValueError(f"unknown record {parts[0]!r}")
            parse, into = parsers[parts[0]]
            into.append(parse(lineno, parts))
        except ValueError as exc:
            raise RigReadError(f"{path.name}, line {lineno}: {exc}") from None
    if not records.joints:
        raise RigReadError(f"{path.name}: no 'joints' lines; not a RigNet rig file")
    return records


def _joint_index(file: str, names: list[str]) -> dict[str, int]:
    """Joint name -> index; names must be unique."""
    index = {n: i for i, n in enumerate(names)}
    if len(index) != len(names):
        twice = next(n for i, n in enumerate(names) if n in names[:i])
        raise RigReadError(f"{file}: the joint name {twice!r} appears twice")
    return index


def _parents(file: str, names: list[str], index: dict[str, int], rec: _Records) -> IntArray:
    """``(J,)`` parent of each joint from the ``hier`` lines (-1: none); the roots are checked."""
    parents = np.full(len(names), -1, dtype=np.int64)
    for lineno, parent, child in rec.hier:
        where = f"{file}, line {lineno}"
        for nm in (parent, child):
            if nm not in index:
                raise RigReadError(f"{where}: 'hier {parent} {child}' names the unknown joint "
                                   f"{nm!r}")
        if parent == child:
            raise RigReadError(f"{where}: joint {child!r} cannot be its own parent")
        if parents[index[child]] >= 0:
            raise RigReadError(f"{where}: joint {child!r} already has the parent "
                               f"{names[parents[index[child]]]!r}; a joint has one parent")
        parents[index[child]] = index[parent]
    for lineno, root in rec.roots:
        where = f"{file}, line {lineno}"
        if root not in index:
            raise RigReadError(f"{where}: the root {root!r} is not a joint of the file")
        if parents[index[root]] >= 0:
            raise RigReadError(f"{where}: the root {root!r} has a parent "
                               f"({names[parents[index[root]]]!r}) in the hier lines")
    return parents


def _skin_weights(
    file: str, index: dict[str, int], rec: _Records, n_vertices: int | None
) -> sp.csr_array | None:
    """``(n, J)`` weights from the ``skin`` lines (``None`` without any)."""
    if not rec.skin:
        return None
    rows, cols, vals = [], [], []
    for lineno, v, joints, ws in rec.skin:
        for j, w in zip(joints, ws):
            if j not in index:
                raise RigReadError(f"{file}, line {lineno}: skin of vertex {v} names "
                                   f"the unknown joint {j!r}")
            rows.append(v)
            cols.append(index[j])
            vals.append(w)
    n = min(max(rows) + 1, _MAX_VERTICES) if n_vertices is None else n_vertices
    if min(rows) < 0 or max(rows) >= n:
        raise RigReadError(f"{file}: a skin vertex index is outside 0..{n - 1}")
    weights = sp.csr_array((vals, (rows, cols)), shape=(n, len(index)))
    with np.errstate(over="ignore"):
        sums = np.asarray(weights.sum(axis=1)).ravel()
    if not np.all(np.isfinite(sums)):
        v = int(np.flatnonzero(~np.isfinite(sums))[0])
        raise RigReadError(f"{file}: the skin weights of vertex {v} do not add up to a "
                           "finite number")
    return weights


def read_rignet(path: str | Path, *, n_vertices: int | None = None) -> Rig:
    """Read a RigNet text rig.

    Parameters
    ----------
    path : str or Path
    n_vertices : int, optional
        Number of mesh vertices; the weight matrix gets this many rows (default: the largest
        vertex index in the file plus one).

    Returns
    -------
    Rig
        Joints ordered parents-first; ``weights`` is ``None`` when the file has no ``skin`` lines.

    Raises
    ------
    RigReadError
        On a malformed line (a missing field, a coordinate that is not finite or beyond
        :data:`geometry.rig.MAX_COORDINATE`, a negative weight), an unknown joint or root name, a
        joint with two parents, a cycle, or a vertex index out of range.
    """
    path = Path(path)
    rec = _read_records(path)
    names = [n for n, _ in rec.joints]
    index = _joint_index(path.name, names)
    parents = _parents(path.name, names, index, rec)
    weights = _skin_weights(path.name, index, rec, n_vertices)
    frames = frames_from_positions(np.array([p for _, p in rec.joints]))
    try:
        return Rig.sorted(names, parents, frames, weights)
    except DualPoseError as exc:
        raise RigReadError(f"{path.name}: {exc}") from None


def _number(token: str) -> float:
    try:
        return float(token)
    except ValueError:
        raise ValueError(f"{token[:40]!r} is not a number") from None


def write_rignet(path: str | Path, rig: Rig, *, precision: int = 8) -> None:
    """Write a rig in RigNet text format (joints, root, hier, and skin when weights exist)."""
    lines = []
    pos = rig.positions
    for name, p in zip(rig.names, pos):
        xyz = " ".join(f"{c:.{precision}g}" for c in p)
        lines.append(f"joints {name} {xyz}")
    for r in rig.roots:
        lines.append(f"root {rig.names[r]}")
    for j, p in enumerate(rig.parents):
        if p >= 0:
            lines.append(f"hier {rig.names[p]} {rig.names[j]}")
    if rig.weights is not None:
        w = sp.csr_array(rig.weights)
        for v in range(w.shape[0]):
            lo, hi = w.indptr[v], w.indptr[v + 1]
            order = np.argsort(-w.data[lo:hi], kind="stable")
            pairs = " ".join(
                f"{rig.names[w.indices[lo + k]]} {w.data[lo + k]:.6g}" for k in order
            )
            if pairs:
                lines.append(f"skin {v} {pairs}")
    write_atomic(path, "\n".join(lines) + "\n")
