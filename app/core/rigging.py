"""A rig for a mesh that has none: ``dualpose rig`` and ``dualpose export`` of a bare mesh.

:func:`auto_rig` is the automatic chain of the paper: skeleton extraction (III-A), bones along
the linkages named after the character's orientation (detected as the window does when a mesh is
opened), and skin binding (IV-A).  :func:`single_joint_rig` is the fallback that carries every
vertex on one root joint.  :func:`with_skin` binds a rig that came without weights.

References
----------
Chen, Wu, Lin, Su (2009), sections III-A (skeleton) and IV-A (binding).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

from app.document.document import DocumentState
from geometry.bones import rig_from_skeleton
from geometry.mesh import TriMesh
from geometry.orientation import detect_orientation
from geometry.rig import Rig, frames_from_positions
from geometry.skeleton import Skeleton


def single_joint_rig(mesh: TriMesh) -> Rig:
    """A rig of one root joint at the bounding-box centre carrying every vertex."""
    lo, hi = mesh.bounds
    weights = sp.csr_array((np.ones(mesh.n_vertices), (np.arange(mesh.n_vertices),
                                                       np.zeros(mesh.n_vertices, dtype=int))),
                           shape=(mesh.n_vertices, 1))
    return Rig(("root",), np.array([-1]), frames_from_positions(((lo + hi) / 2)[None]), weights)


def named_bones(mesh: TriMesh, skeleton: Skeleton, *,
                bones_per_linkage: int | None = None) -> Rig:
    """The bones of ``skeleton`` (no weights), their joints named after the orientation of
    ``mesh`` (:func:`geometry.orientation.detect_orientation`)."""
    orientation = detect_orientation(mesh.vertices, mesh.faces)
    return rig_from_skeleton(skeleton, bones_per_linkage=bones_per_linkage,
                             orientation=orientation)


def auto_rig(mesh: TriMesh) -> Rig:
    """Skeleton extraction, bones along the linkages and skin binding (paper III-A, IV-A)."""
    from geometry.binding import bind_skin
    from geometry.skeleton import extract_skeleton

    rig = named_bones(mesh, extract_skeleton(mesh))
    return rig.with_weights(bind_skin(mesh, rig))


def with_skin(state: DocumentState) -> DocumentState:
    """The document with its rig's skin bound when the rig has no weights (else as it is)."""
    if state.mesh is None or state.rig is None or state.rig.weights is not None:
        return state
    from geometry.binding import bind_skin

    return dataclasses.replace(state, rig=state.rig.with_weights(bind_skin(state.mesh,
                                                                           state.rig)))
