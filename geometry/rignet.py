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
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from geometry.atomic import write_atomic
from geometry.errors import DualPoseError
from geometry.rig import Rig, frames_from_positions

logger = logging.getLogger(__name__)


class RigReadError(DualPoseError):
    """A rig file could not be read."""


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
        On a malformed line, an unknown joint name, a cycle, or a vertex index out of range.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RigReadError(f"{path.name}: cannot read the rig file ({exc})") from None
    names: list[str] = []
    positions: list[tuple[float, float, float]] = []
    hier: list[tuple[str, str]] = []
    skin_rows: list[tuple[int, list[str], list[float]]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            tag = parts[0]
            if tag == "joints":
                names.append(parts[1])
                positions.append((float(parts[2]), float(parts[3]), float(parts[4])))
            elif tag == "root":
                _ = parts[1]
            elif tag == "hier":
                hier.append((parts[1], parts[2]))
            elif tag == "skin":
                if len(parts) < 4 or (len(parts) - 2) % 2:
                    raise ValueError("a skin line needs a vertex and joint/weight pairs")
                skin_rows.append(
                    (int(parts[1]), parts[2::2], [float(w) for w in parts[3::2]])
                )
            else:
                raise ValueError(f"unknown record {tag!r}")
        except (IndexError, ValueError) as exc:
            raise RigReadError(f"{path.name}, line {lineno}: {exc or 'too few fields'}") from None
    if not names:
        raise RigReadError(f"{path.name}: no 'joints' lines; not a RigNet rig file")
    index = {n: i for i, n in enumerate(names)}
    if len(index) != len(names):
        raise RigReadError(f"{path.name}: a joint name appears twice")
    parents = np.full(len(names), -1, dtype=np.int64)
    for parent, child in hier:
        if parent not in index or child not in index:
            raise RigReadError(f"{path.name}: 'hier {parent} {child}' names an unknown joint")
        parents[index[child]] = index[parent]
    weights = None
    if skin_rows:
        rows, cols, vals = [], [], []
        for v, joints, ws in skin_rows:
            for j, w in zip(joints, ws):
                if j not in index:
                    raise RigReadError(f"{path.name}: skin of vertex {v} names unknown joint {j}")
                rows.append(v)
                cols.append(index[j])
                vals.append(w)
        n = max(rows) + 1 if n_vertices is None else n_vertices
        if min(rows) < 0 or max(rows) >= n:
            raise RigReadError(f"{path.name}: a skin vertex index is outside 0..{n - 1}")
        weights = sp.csr_array((vals, (rows, cols)), shape=(n, len(names)))
    frames = frames_from_positions(np.array(positions))
    try:
        return Rig.sorted(names, parents, frames, weights)
    except DualPoseError as exc:
        raise RigReadError(f"{path.name}: {exc}") from None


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
