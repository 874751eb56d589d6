"""The mesh table of ``shared/data/SOURCES.md`` (measured there with pymeshlab and trimesh).

Reading the table rather than copying its numbers keeps the tests honest when the data changes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class MeshFacts:
    file: str
    n_vertices: int
    n_faces: int
    n_components: int
    watertight: bool
    manifold: bool
    consistent_winding: bool
    n_nonmanifold_edges: int | None
    n_nonmanifold_vertices: int | None
    n_boundary_edges: int | None
    genus: int | None
    n_coincident_vertices: int | None


def _yes(cell: str) -> bool:
    return cell.strip().lower().startswith("yes")


def _int(pattern: str, text: str) -> int | None:
    m = re.search(pattern, text)
    return int(m.group(1)) if m else None


def read_mesh_table(shared_data: Path) -> dict[str, MeshFacts]:
    """``{file name: facts}`` for every row of the Meshes table."""
    out: dict[str, MeshFacts] = {}
    for line in (shared_data / "SOURCES.md").read_text(encoding="utf-8").splitlines():
        if not line.startswith("| `meshes/"):
            continue
        c = line.split("|")
        if len(c) != 12:
            raise ValueError(f"unexpected SOURCES.md row: {line[:80]}")
        name = c[1].strip().strip("`").removeprefix("meshes/")
        manifold_cell, notes = c[8], c[10]
        out[name] = MeshFacts(
            file=name,
            n_vertices=int(c[4]),
            n_faces=int(c[5]),
            n_components=int(c[6]),
            watertight=_yes(c[7]),
            manifold=_yes(manifold_cell),
            consistent_winding=_yes(c[9]),
            n_nonmanifold_edges=_int(r"(\d+) nm edges", manifold_cell),
            n_nonmanifold_vertices=_int(r"(\d+) nm verts", manifold_cell),
            n_boundary_edges=_int(r"(\d+) boundary edges", notes),
            genus=_int(r"genus (\d+)", notes),
            n_coincident_vertices=_int(r"(\d+) (?:pairs of )?coincident", notes),
        )
    return out


def cube() -> tuple[np.ndarray, np.ndarray]:
    """Unit cube, 8 vertices and 12 outward, consistently oriented triangles."""
    v = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        dtype=np.float64,
    )
    f = np.array(
        [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
         [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]],
        dtype=np.int64,
    )
    return v, f


def torus(n_major: int = 12, n_minor: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A closed genus-1 torus grid, outward oriented."""
    u, w = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a, b = 2 * np.pi * u / n_major, 2 * np.pi * w / n_minor
    r = 2.0 + 0.5 * np.cos(b)
    v = np.stack([r * np.cos(a), r * np.sin(a), 0.5 * np.sin(b)], axis=-1).reshape(-1, 3)
    idx = lambda i, j: (i % n_major) * n_minor + (j % n_minor)  # noqa: E731
    i, j = u.reshape(-1), w.reshape(-1)
    q00, q10, q11, q01 = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
    f = np.concatenate([np.stack([q00, q10, q11], 1), np.stack([q00, q11, q01], 1)])
    return v, f.astype(np.int64)
