"""The triangle mesh value type shared by every stage."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geometry.types import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class TriMesh:
    """An immutable triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions.
    faces : (m, 3) int64
        Vertex indices of each triangle, counter-clockwise seen from outside.

    The arrays are made read-only so that a mesh held by the document (and by undo commands)
    can be shared without copies.
    """

    vertices: FloatArray
    faces: IntArray
    name: str = field(default="")

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must have shape (n, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"faces must have shape (m, 3), got {f.shape}")
        v.flags.writeable = False
        f.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper corners of the axis-aligned bounding box, each ``(3,)``."""
        if self.n_vertices == 0:
            z = np.zeros(3)
            return z, z
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def bbox_diagonal(self) -> float:
        lo, hi = self.bounds
        return float(np.linalg.norm(hi - lo))

    def with_vertices(self, vertices: FloatArray) -> TriMesh:
        """The same connectivity with new positions."""
        return TriMesh(vertices, self.faces, self.name)

    def equals(self, other: TriMesh) -> bool:
        return (
            self.vertices.shape == other.vertices.shape
            and self.faces.shape == other.faces.shape
            and bool(np.array_equal(self.vertices, other.vertices))
            and bool(np.array_equal(self.faces, other.faces))
        )
