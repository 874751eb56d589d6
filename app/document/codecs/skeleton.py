"""The extracted skeleton in a project: the skeleton file's dict (``geometry/skeleton/io.py``) in
the manifest, its per-vertex correspondence as arrays (exact, and compact)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from app.document.codecs.base import MAX_COORDINATE, Codec, Reader, Writer, obj
from app.document.codecs.mesh import vertex_limit
from app.document.document import DocumentState
from geometry.errors import DualPoseError
from geometry.skeleton import Skeleton
from geometry.skeleton.io import skeleton_from_dict, skeleton_to_dict


def _encode(skeleton: Skeleton | None, w: Writer) -> dict[str, Any] | None:
    if skeleton is None:
        return None
    d = skeleton_to_dict(skeleton)
    d.pop("vertex_linkage", None)
    d.pop("vertex_param", None)
    # Per-vertex arrays go to .npy: exact (the dict rounds vertex_param) and compact.
    w.array("skeleton_vertex_linkage", skeleton.vertex_linkage)
    w.array("skeleton_vertex_param", skeleton.vertex_param)
    return d


def _decode(r: Reader, d: Any, loaded: DocumentState) -> Skeleton | None:
    if d is None:
        return None
    sd = dict(obj(r, d, "skeleton"))
    per_vertex = vertex_limit(loaded.mesh)
    vl = r.array("skeleton_vertex_linkage", "skeleton vertex_linkage", "i", (None,), per_vertex)
    vp = r.array("skeleton_vertex_param", "skeleton vertex_param", "f", vl.shape, per_vertex)
    if loaded.mesh is not None and vl.size not in (0, loaded.mesh.n_vertices):
        raise r.fail("the skeleton's vertex correspondence does not fit the mesh")
    sd["vertex_linkage"] = vl.tolist()
    sd["vertex_param"] = vp.tolist()
    try:
        skeleton = skeleton_from_dict(sd)
    except DualPoseError as exc:
        raise r.fail(f"skeleton: {exc}") from None
    if not np.all(np.abs(skeleton.nodes) <= MAX_COORDINATE) or not all(
            np.all(np.abs(lk.points) <= MAX_COORDINATE) for lk in skeleton.linkages):
        raise r.fail(f"skeleton: its points must be finite, within {MAX_COORDINATE:g} of "
                     "the origin")
    # The dict path rounds the parameters; the .npy holds them exactly.
    return replace(skeleton, vertex_param=vp) if vp.size else skeleton


SKELETON = Codec("skeleton", _encode, _decode)
