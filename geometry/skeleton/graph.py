"""The skeleton graph value type: typed nodes, linkages as point chains, vertex correspondence.

References
----------
Chen, Wu, Lin, Su (2009), section III-A: end points, joint points, connection points, linkages.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from geometry.errors import GeometryError
from geometry.polyline import polyline_length
from geometry.types import FloatArray, IntArray


class NodeKind(IntEnum):
    """Type of a skeleton node, as the paper names them."""

    END = 0  #: a limb tip (degree 1)
    JOINT = 1  #: where more than two linkages meet
    CONNECTION = 2  #: a bend or articulation inside a linkage (degree 2)


@dataclass(frozen=True, eq=False)
class Linkage:
    """One limb segment between two nodes.

    Parameters
    ----------
    start, end : int
        Node indices at the two ends.
    points : (p, 3) float64
        Ordered chain of points inside the mesh from ``nodes[start]`` to ``nodes[end]``
        (both included), ``p >= 2``.
    """

    start: int
    end: int
    points: FloatArray

    def __post_init__(self) -> None:
        pts = np.ascontiguousarray(self.points, dtype=np.float64).copy()
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
            raise GeometryError(f"a linkage needs at least two 3D points, got {pts.shape}")
        pts.flags.writeable = False
        object.__setattr__(self, "points", pts)

    @property
    def length(self) -> float:
        return polyline_length(self.points)


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A curve skeleton of a mesh.

    Parameters
    ----------
    nodes : (k, 3) float64
        Node positions.
    kinds : (k,) int64
        :class:`NodeKind` of each node.
    linkages : tuple of Linkage
        The edges of the graph, each a chain of points.
    root : int
        Index of the root node (by default the joint nearest the centre of mass).
    vertex_linkage : (n,) int64
        For each mesh vertex, the linkage it corresponds to, ``-1`` when none.
    vertex_param : (n,) float64
        For each mesh vertex, the arc-length fraction in ``[0, 1]`` along its linkage (from
        ``start`` to ``end``).
    notes : tuple of str
        Human-readable remarks on how the skeleton was made (default empty).
    """

    nodes: FloatArray
    kinds: IntArray
    linkages: tuple[Linkage, ...]
    root: int
    vertex_linkage: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    vertex_param: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: what the extraction did to the input (welding, parts joined or ignored, branches pruned).
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        nodes = np.asarray(self.nodes, dtype=np.float64).reshape(-1, 3).copy()
        kinds = np.asarray(self.kinds, dtype=np.int64).copy()
        vl = np.asarray(self.vertex_linkage, dtype=np.int64).copy()
        vp = np.asarray(self.vertex_param, dtype=np.float64).copy()
        k = nodes.shape[0]
        if kinds.shape != (k,):
            raise GeometryError("skeleton kinds must have one entry per node")
        if not 0 <= self.root < max(k, 1):
            raise GeometryError("skeleton root is not a node")
        for link in self.linkages:
            if not (0 <= link.start < k and 0 <= link.end < k):
                raise GeometryError("a linkage refers to a node that does not exist")
        if vl.shape != vp.shape:
            raise GeometryError("vertex_linkage and vertex_param must have the same length")
        if vl.size and (vl.max() >= len(self.linkages) or vl.min() < -1):
            raise GeometryError("vertex_linkage refers to a linkage that does not exist")
        for a in (nodes, kinds, vl, vp):
            a.flags.writeable = False
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "kinds", kinds)
        object.__setattr__(self, "linkages", tuple(self.linkages))
        object.__setattr__(self, "vertex_linkage", vl)
        object.__setattr__(self, "vertex_param", vp)
        object.__setattr__(self, "notes", tuple(str(n) for n in self.notes))

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    def degree(self) -> IntArray:
        """``(k,)`` number of linkages at each node."""
        deg = np.zeros(self.n_nodes, dtype=np.int64)
        for link in self.linkages:
            deg[link.start] += 1
            deg[link.end] += 1
        return deg

    def edges(self) -> IntArray:
        """``(L, 2)`` node pairs of the linkages."""
        return np.array([(lk.start, lk.end) for lk in self.linkages], dtype=np.int64).reshape(-1, 2)

    def with_root(self, root: int) -> Skeleton:
        return replace(self, root=int(root))
