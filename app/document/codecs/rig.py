"""The rig in a project: joint names in the manifest; parents, rest frames and the skin weights
(a CSR matrix: data, indices, pointers) as arrays."""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from app.document.codecs.base import MAX_COORDINATE, Codec, Reader, Writer, obj
from app.document.codecs.mesh import vertex_limit
from app.document.document import DocumentState
from geometry.errors import DualPoseError
from geometry.mesh import TriMesh
from geometry.rig import Rig

#: joints of a rig
MAX_JOINTS = 10_000
#: a weight, and a vertex's sum of weights (which must be 1), may be off by this much
WEIGHT_TOLERANCE = 1e-3


def _encode(rig: Rig | None, w: Writer) -> dict[str, Any] | None:
    if rig is None:
        return None
    rec: dict[str, Any] = {"names": list(rig.names),
                           "parents": w.array("rig_parents", rig.parents),
                           "rest_frames": w.array("rig_rest_frames", rig.rest_frames),
                           "weights": None}
    if rig.weights is not None:
        wt = sp.csr_array(rig.weights)
        rec["weights"] = {"shape": list(wt.shape),
                          "data": w.array("rig_weights_data", wt.data.astype(np.float64)),
                          "indices": w.array("rig_weights_indices", wt.indices.astype(np.int64)),
                          "indptr": w.array("rig_weights_indptr", wt.indptr.astype(np.int64))}
    return rec


def _decode(r: Reader, d: Any, loaded: DocumentState) -> Rig | None:
    if d is None:
        return None
    rd = obj(r, d, "rig")
    names = rd.get("names")
    if (not isinstance(names, list) or not 1 <= len(names) <= MAX_JOINTS
            or not all(isinstance(x, str) for x in names)):
        raise r.fail(f"'rig.names' must be a list of 1 to {MAX_JOINTS} strings")
    nj = len(names)
    parents = r.array(rd.get("parents"), "rig parents", "i", (nj,), nj)
    frames = r.array(rd.get("rest_frames"), "rig rest frames", "f", (nj, 4, 4), nj)
    if np.any(np.abs(frames) > MAX_COORDINATE):
        raise r.fail(f"rig rest frames: beyond {MAX_COORDINATE:g} from the origin")
    weights = None
    if rd.get("weights") is not None:
        weights = _weights(r, obj(r, rd["weights"], "rig.weights"), nj, loaded.mesh)
    try:
        rig = Rig(tuple(names), parents, frames, weights)
    except DualPoseError as exc:
        raise r.fail(f"rig: {exc}") from None
    if np.any(np.abs(np.linalg.det(frames[:, :3, :3])) < 1e-12):
        raise r.fail("a rig rest frame is singular")
    return rig


def _weights(r: Reader, wd: dict, nj: int, mesh: TriMesh | None) -> sp.csr_array:
    """The ``(n_vertices, nj)`` skin weights: each in [0, 1], each vertex's summing to 1."""
    shape = wd.get("shape")
    if (not isinstance(shape, list) or len(shape) != 2 or shape[1] != nj
            or not isinstance(shape[0], int) or not 0 <= shape[0] <= vertex_limit(mesh)):
        raise r.fail("'rig.weights.shape' must be [n_vertices, n_joints]")
    if mesh is not None and shape[0] != mesh.n_vertices:
        raise r.fail(f"the rig's weights have {shape[0]} rows for {mesh.n_vertices} vertices")
    data = r.array(wd.get("data"), "rig weights", "f", (None,), shape[0] * nj)
    ind = r.array(wd.get("indices"), "rig weight indices", "i", data.shape, data.size)
    ptr = r.array(wd.get("indptr"), "rig weight pointers", "i", (shape[0] + 1,), shape[0] + 1)
    if (ptr[0] != 0 or ptr[-1] != data.size or np.any(np.diff(ptr) < 0)
            or (ind.size and (ind.min() < 0 or ind.max() >= nj))):
        raise r.fail("the rig's weight matrix is inconsistent")
    if np.any(data < 0) or np.any(data > 1.0 + WEIGHT_TOLERANCE):
        raise r.fail("rig weights: each weight must lie in [0, 1]")
    weights = sp.csr_array((data, ind, ptr), shape=tuple(shape))
    sums = np.asarray(weights.sum(axis=1)).ravel()
    off = np.flatnonzero(np.abs(sums - 1.0) > WEIGHT_TOLERANCE)
    if off.size:
        raise r.fail(f"rig weights: each vertex's weights must sum to 1 (vertex "
                     f"{off[0]} sums to {sums[off[0]]:.6g})")
    return weights


RIG = Codec("rig", _encode, _decode)
